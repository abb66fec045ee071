//! Replays the map stage of a `cogmap run` through the solver: the run directory's `actions.csv` and
//! `links.csv` give, in order, every `CREATE_NODE` (a new experience placed by its odometry link) and every
//! `CREATE_EDGE` (a loop-closure link unless it duplicates one, then an optimisation), exactly the
//! sequence of graphs the experience map optimised. One persistent [`Solver`], warm-started, as
//! `ExperienceMap` does; the graph is rebuilt before each solve as `ExperienceMap::pose_graph` does.
//!
//! Run: `cogmap run bags/irat_synth.bag --out /tmp/exp-run` once, then
//! `COGMAP_RUN_DIR=/tmp/exp-run cargo bench -p cogmap-expmap --bench replay` (default directory
//! `/tmp/exp-run`; without it the bench says so and exits). Prints the total solve time (target: the
//! 16-minute synthetic bag's map stage ≤ 3 s), how the solves ended, and the baseline: the same replay
//! with a fresh solver per solve (symbolic analysis every time, no early stop).
use cogmap_core::Pose2;
use cogmap_expmap::{Edge, Params, PoseGraph, Solver};
use std::collections::BTreeMap;
use std::path::PathBuf;
use std::time::Instant;

struct Link {
    from: usize,
    to: usize,
    delta: Pose2,
    loop_closure: bool,
    /// From the run's `map.g2o` (the map's own weights and yaw-rate calibrated deltas) when it has one.
    information: Option<[[f64; 3]; 3]>,
}

/// An action of `actions.csv`: kind, `src_id`, `dest_id`.
type Action = (String, usize, usize);

/// The links and actions of a run directory.
fn read(dir: &std::path::Path) -> Result<(Vec<Link>, Vec<Action>), String> {
    let text = |f: &str| std::fs::read_to_string(dir.join(f)).map_err(|e| format!("{}: {e}", dir.join(f).display()));
    let links = text("links.csv")?
        .lines()
        .skip(1)
        .map(|l| {
            let v: Vec<&str> = l.split(',').collect();
            let num = |k: usize| v.get(k).and_then(|x| x.parse::<f64>().ok()).ok_or(format!("links.csv: bad line {l}"));
            let (d, h) = (num(2)?, num(3)?);
            Ok(Link {
                from: num(0)? as usize,
                to: num(1)? as usize,
                delta: Pose2::new(d * h.cos(), d * h.sin(), num(4)?),
                loop_closure: v.get(6) == Some(&"true"),
                information: None,
            })
        })
        .collect::<Result<Vec<Link>, String>>()?;
    let mut links = links;
    if let Ok(f) = std::fs::File::open(dir.join("map.g2o")) {
        let g = cogmap_expmap::g2o::read(std::io::BufReader::new(f)).map_err(|e| format!("map.g2o: {e}"))?;
        if g.edges.len() == links.len() {
            for (l, e) in links.iter_mut().zip(&g.edges) {
                (l.delta, l.information) = (e.delta, Some(e.information));
            }
        }
    }
    let actions = text("actions.csv")?
        .lines()
        .skip(1)
        .map(|l| {
            let v: Vec<&str> = l.split(',').collect();
            let id =
                |k: usize| v.get(k).and_then(|x| x.parse::<usize>().ok()).ok_or(format!("actions.csv: bad line {l}"));
            Ok((v.get(1).unwrap_or(&"").to_string(), id(2)?, id(3)?))
        })
        .collect::<Result<Vec<_>, String>>()?;
    Ok((links, actions))
}

struct Outcome {
    seconds: f64,
    solves: usize,
    factorisations: usize,
    iterations: usize,
    cpu: f64,
    symbolic: f64,
    factor: f64,
    skipped: usize,
    skipped_seconds: f64,
    terminations: BTreeMap<String, usize>,
    poses: Vec<Pose2>,
}

fn replay(links: &[Link], actions: &[Action], params: &Params, persistent: bool) -> Outcome {
    let information = params.information();
    let sp = params.map_solver();
    let mut solver = Solver::new();
    let mut poses: Vec<Pose2> = Vec::new();
    let mut edges: Vec<Edge> = Vec::new();
    let mut next = 0;
    let mut out = Outcome {
        seconds: 0.0,
        solves: 0,
        factorisations: 0,
        iterations: 0,
        cpu: 0.0,
        symbolic: 0.0,
        factor: 0.0,
        skipped: 0,
        skipped_seconds: 0.0,
        terminations: BTreeMap::new(),
        poses: Vec::new(),
    };
    for (kind, src, dest) in actions {
        let mut take = |closure: bool| {
            if let Some(l) = links.get(next).filter(|l| l.loop_closure == closure) {
                next += 1;
                Some(Edge {
                    from: l.from,
                    to: l.to,
                    delta: l.delta,
                    information: l.information.unwrap_or(information),
                    offset: None,
                })
            } else {
                None
            }
        };
        match kind.as_str() {
            "CREATE_NODE" => {
                if poses.is_empty() {
                    poses.push(Pose2::new(
                        0.0,
                        0.0,
                        cogmap_core::OdometryParams::default().exp_initial_em_deg.to_radians(),
                    ));
                } else if let Some(e) = take(false) {
                    let p = poses[e.from];
                    let (s, c) = p.theta.sin_cos();
                    poses.push(Pose2::new(
                        p.x + c * e.delta.x - s * e.delta.y,
                        p.y + s * e.delta.x + c * e.delta.y,
                        cogmap_core::angle::wrap_pi(p.theta + e.delta.theta),
                    ));
                    edges.push(e);
                }
            }
            "CREATE_EDGE" => {
                if let Some(e) = take(true) {
                    debug_assert_eq!((e.from, e.to), (*src, *dest));
                    edges.push(e);
                }
                let t = Instant::now();
                let c = cpu_seconds();
                let mut graph = PoseGraph { poses: poses.clone(), ids: Vec::new(), edges: edges.clone(), fixed: 0 };
                let r = if persistent { solver.solve(&mut graph, &sp) } else { Solver::new().solve(&mut graph, &sp) };
                poses.clone_from(&graph.poses);
                out.seconds += t.elapsed().as_secs_f64();
                out.cpu += cpu_seconds() - c;
                out.solves += 1;
                out.factorisations += r.factorizations;
                out.iterations += r.iterations;
                out.symbolic += r.symbolic_seconds;
                out.factor += r.factor_seconds;
                out.skipped += usize::from(r.iterations == 0);
                if r.iterations == 0 {
                    out.skipped_seconds += r.seconds;
                }
                *out.terminations.entry(format!("{:?}", r.termination)).or_default() += 1;
            }
            _ => {}
        }
    }
    out.poses = poses;
    out
}

/// CPU time of this thread, seconds (`/proc/thread-self/schedstat`), so that figures on a shared machine
/// are not inflated by waiting for a core.
fn cpu_seconds() -> f64 {
    std::fs::read_to_string("/proc/thread-self/schedstat")
        .ok()
        .and_then(|s| s.split_whitespace().next().and_then(|v| v.parse::<u64>().ok()))
        .map_or(f64::NAN, |ns| ns as f64 * 1e-9)
}

fn main() {
    let dir = PathBuf::from(std::env::var("COGMAP_RUN_DIR").unwrap_or_else(|_| "/tmp/exp-run".into()));
    let (links, actions) = match read(&dir) {
        Ok(v) => v,
        Err(e) => {
            println!(
                "replay: no run directory ({e}); run `cogmap run bags/irat_synth.bag --out {}` first",
                dir.display()
            );
            return;
        }
    };
    // `EXPMAP_PHI` overrides `dcs_phi` (to see what the guard costs or gains)
    let mut params = Params::default();
    if let Some(v) = std::env::var("EXPMAP_PHI").ok().and_then(|v| v.parse().ok()) {
        params.dcs_phi = v;
    }
    if let Some(v) = std::env::var("EXPMAP_FTOL").ok().and_then(|v| v.parse().ok()) {
        params.function_tolerance = v;
    }
    // `EXPMAP_DEFER` overrides `defer_tolerance`
    if let Some(v) = std::env::var("EXPMAP_DEFER").ok().and_then(|v| v.parse().ok()) {
        params.defer_tolerance = v;
    }
    let n_edge = actions.iter().filter(|a| a.0 == "CREATE_EDGE").count();
    println!(
        "replay of {}: {} actions ({} CREATE_EDGE), {} links ({} loop closures)",
        dir.display(),
        actions.len(),
        n_edge,
        links.len(),
        links.iter().filter(|l| l.loop_closure).count()
    );
    // `REPLAY_PERSISTENT_ONLY` (set) skips the fresh-solver baseline
    let new = replay(&links, &actions, &params, true);
    if std::env::var_os("REPLAY_PERSISTENT_ONLY").is_some() {
        report("persistent solver (the map's)", &new);
        return;
    }
    let base = replay(&links, &actions, &params, false);
    for (name, o) in [("fresh solver per solve (baseline)", &base), ("persistent solver (the map's)", &new)] {
        report(name, o);
    }
    println!("solves that stopped at once took {:.3} s in the solver", new.skipped_seconds);
    let max_diff = base.poses.iter().zip(&new.poses).map(|(a, b)| (a.x - b.x).hypot(a.y - b.y)).fold(0.0, f64::max);
    println!(
        "ratio persistent/baseline {:.3}; largest position difference of the final maps {max_diff:.2e} m",
        new.seconds / base.seconds
    );
    let verdict = |t: f64| if t <= 3.0 { "met" } else { "NOT met" };
    println!("target: map stage <= 3 s: wall {}, CPU {}", verdict(new.seconds), verdict(new.cpu));
}

/// One line of a replay's totals.
fn report(name: &str, o: &Outcome) {
    {
        println!(
            "{name:34} {:7.3} s ({:.3} s CPU; symbolic {:.3} s, factor+solve {:.3} s)  {} solves ({} stopped at once), {} iterations, {} factorisations ({:.2} per solve), {:.3} ms per solve  {:?}",
            o.seconds,
            o.cpu,
            o.symbolic,
            o.factor,
            o.solves,
            o.skipped,
            o.iterations,
            o.factorisations,
            o.factorisations as f64 / o.solves.max(1) as f64,
            1e3 * o.seconds / o.solves.max(1) as f64,
            o.terminations
        );
    }
}
