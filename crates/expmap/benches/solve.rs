//! Solve-time and accuracy benchmark of the experience-map back ends on synthetic pose graphs.
//!
//! Graphs of 1 000, 3 000 and 10 000 experiences: noisy laps of a circular track (100 experiences a lap,
//! ~0.1 m apart, lap radius varying by ±5 cm), odometry links with σ = 1 cm / 0.01 rad, ~8 % of the
//! experiences with a loop-closure link to the previous lap (σ = 5 mm / 5 mrad) and ~0.2 % wrong loop
//! closures (to a random experience, measured as "same place"). All links weigh `Ω = diag(1, 1, 10)`
//! and LM uses the map's defaults: Huber δ = 0.05 with the DCS guard `Φ = dcs_phi` on loop closures.
//! For each graph:
//! - LM cold (from dead reckoning, a fresh [`Solver`]) and warm (the map's situation: the solver that
//!   converged on the graph without the newest loop closure, which is then appended), times as the
//!   median of several runs; the same without the guard (the paper's Huber problem, the baseline of
//!   the robustness target) and on the graph without the wrong closures (the clean reference);
//! - OpenRatSLAM relaxation: 20 passes (what one action does), 2 000 passes from dead reckoning, and,
//!   up to 3 000 experiences, online (20 passes after every action, the way OpenRatSLAM runs it);
//! - position RMSE against the generated ground truth after SE(2) alignment.
//!
//! Run: `cargo bench -p cogmap-expmap --bench solve`.
use cogmap_core::Pose2;
use cogmap_expmap::{aligned_rmse, relax, solve, Edge, Loss, Params, PoseGraph, SolveReport, Solver, SolverParams};
use laps::PER_LAP;
use std::time::Instant;

mod laps;

struct Problem {
    truth: Vec<Pose2>,
    graph: PoseGraph,
    /// Index into `graph.edges` of the newest loop closure (the one the warm start adds last).
    last_closure: usize,
    wrong: usize,
    /// The same graph without the wrong loop closures.
    clean: PoseGraph,
}

/// The laps graph ([`laps`]) with 0.2 % wrong closures (at least one), every link weighing the map's
/// default information.
fn generate(n: usize, seed: u64) -> Problem {
    let w = Params::default().information();
    let n_wrong = ((0.002 * n as f64).round() as usize).max(1);
    let laps::Laps { truth, graph, closures } = laps::laps(n, seed, n_wrong, |_| w);
    let last_closure = closures.iter().rev().find(|c| c.1).map_or(0, |c| c.0);
    let wrong_edges: Vec<usize> = closures.iter().filter(|c| !c.1).map(|c| c.0).collect();
    let clean_edges =
        graph.edges.iter().enumerate().filter(|(k, _)| !wrong_edges.contains(k)).map(|(_, e)| *e).collect();
    let clean = PoseGraph { poses: graph.poses.clone(), edges: clean_edges, ..Default::default() };
    Problem { truth, graph, last_closure, wrong: wrong_edges.len(), clean }
}

/// CPU time of this thread, seconds (`/proc/thread-self/schedstat`, nanoseconds on the CPU), so figures
/// on a shared, loaded machine are not inflated by waiting for a core. The kernel updates it at context
/// switches and ticks, so below a few milliseconds it is coarse (it can read 0).
fn cpu_seconds() -> f64 {
    std::fs::read_to_string("/proc/thread-self/schedstat")
        .ok()
        .and_then(|s| s.split_whitespace().next().and_then(|v| v.parse::<u64>().ok()))
        .map_or(f64::NAN, |ns| ns as f64 * 1e-9)
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(|a, b| a.total_cmp(b));
    v[v.len() / 2]
}

/// Solves a fresh copy `reps` times; returns the last result and the median (wall, CPU) times.
fn timed_solve(start: &PoseGraph, params: &SolverParams, reps: usize) -> (PoseGraph, SolveReport, (f64, f64)) {
    let (mut wall, mut cpu) = (Vec::new(), Vec::new());
    let mut out = None;
    for _ in 0..reps {
        let mut g = start.clone();
        let c = cpu_seconds();
        let r = solve(&mut g, params);
        cpu.push(cpu_seconds() - c);
        wall.push(r.seconds);
        out = Some((g, r));
    }
    let (g, r) = out.expect("reps > 0");
    (g, r, (median(wall), median(cpu)))
}

fn ms((wall, cpu): (f64, f64)) -> String {
    format!("{:8.2} ms ({:7.2} CPU)", wall * 1e3, cpu * 1e3)
}

/// OpenRatSLAM's online use: the graph grows one experience (and its links) at a time, 20 passes after
/// every action.
fn relax_online(p: &Problem) -> (Vec<Pose2>, f64) {
    let start = Instant::now();
    let g = &p.graph;
    let mut poses: Vec<Pose2> = Vec::with_capacity(g.poses.len());
    let mut sub = PoseGraph::default();
    let mut e = 0;
    for k in 0..g.poses.len() {
        // a new experience is placed by its odometry link from the previous one
        let pose = if k == 0 { g.poses[0] } else { poses[k - 1].compose(&g.edges[e].delta) };
        poses.push(pose);
        sub.poses = poses.clone();
        while e < g.edges.len() && g.edges[e].from.max(g.edges[e].to) <= k {
            sub.edges.push(g.edges[e]);
            e += 1;
        }
        relax(&mut sub, 20, 0.5);
        poses = sub.poses.clone();
    }
    (poses, start.elapsed().as_secs_f64())
}

/// The warm re-solve: per run a solver converges on `without` (untimed), then solves `with` (the
/// same graph plus the newest closure appended, from that optimum).
fn timed_warm(
    without: &PoseGraph,
    newest: Edge,
    params: &SolverParams,
    reps: usize,
) -> (PoseGraph, SolveReport, (f64, f64)) {
    let to_convergence = SolverParams { max_iterations: 1000, max_seconds: 120.0, ..*params };
    let (mut wall, mut cpu) = (Vec::new(), Vec::new());
    let mut out = None;
    for _ in 0..reps {
        let mut solver = Solver::new();
        let mut g = without.clone();
        solver.solve(&mut g, &to_convergence);
        g.edges.push(newest);
        let c = cpu_seconds();
        let r = solver.solve(&mut g, params);
        cpu.push(cpu_seconds() - c);
        wall.push(r.seconds);
        out = Some((g, r));
    }
    let (g, r) = out.expect("reps > 0");
    (g, r, (median(wall), median(cpu)))
}

fn verdict(ok: bool) -> &'static str {
    if ok {
        "met"
    } else {
        "NOT met"
    }
}

/// The three robust settings the benchmark compares: the map's (Huber + DCS), Huber only, plain least squares.
struct Settings {
    lm: SolverParams,
    huber: SolverParams,
    ls: SolverParams,
}

/// Times of the LM rows a graph size prints, for its ratios and targets: `(wall, CPU)` seconds.
struct LmRows {
    cold: (f64, f64),
    warm: (f64, f64),
    huber: (f64, f64),
    rmse_lm: f64,
    rmse_clean: f64,
    rmse_h: f64,
    rmse_hc: f64,
}

/// One result line: time, iterations, factorisations, termination, costs, RMSE.
fn line(name: &str, t: (f64, f64), r: &SolveReport, rmse: f64) {
    println!(
        "{name:28} {}  {:3} it, {:3} factorisations ({:?}; symbolic {:.2} ms, factor+solve {:.2} ms)  cost {:.4e} -> {:.4e}  RMSE {rmse:.4} m",
        ms(t),
        r.iterations,
        r.factorizations,
        r.termination,
        r.symbolic_seconds * 1e3,
        r.factor_seconds * 1e3,
        r.initial_cost,
        r.final_cost
    )
}

/// The cold solves with each setting, with and without the wrong closures, and the warm solve after
/// one new closure.
fn lm_rows(p: &Problem, s: &Settings, reps: usize) -> LmRows {
    let g = &p.graph;
    let (cold, rc, t_cold) = timed_solve(g, &s.lm, reps);
    let rmse_lm = aligned_rmse(&cold.poses, &p.truth);
    line("LM cold (Huber + DCS)", t_cold, &rc, rmse_lm);
    let (clean, rcl, t_clean) = timed_solve(&p.clean, &s.lm, reps);
    let rmse_clean = aligned_rmse(&clean.poses, &p.truth);
    line("LM cold, no wrong LC", t_clean, &rcl, rmse_clean);
    let (cold_h, rh, t_h) = timed_solve(g, &s.huber, reps);
    let rmse_h = aligned_rmse(&cold_h.poses, &p.truth);
    line("Huber only cold (no guard)", t_h, &rh, rmse_h);
    let (clean_h, rhc, t_hc) = timed_solve(&p.clean, &s.huber, reps);
    let rmse_hc = aligned_rmse(&clean_h.poses, &p.truth);
    line("Huber only, no wrong LC", t_hc, &rhc, rmse_hc);
    let (cold_ls, rls, t_ls) = timed_solve(g, &s.ls, reps);
    line("plain LS cold", t_ls, &rls, aligned_rmse(&cold_ls.poses, &p.truth));
    let mut without = g.clone();
    let newest = without.edges.remove(p.last_closure);
    let (warm, rw, t_warm) = timed_warm(&without, newest, &s.lm, reps);
    line("LM warm (+1 LC)", t_warm, &rw, aligned_rmse(&warm.poses, &p.truth));
    LmRows { cold: t_cold, warm: t_warm, huber: t_h, rmse_lm, rmse_clean, rmse_h, rmse_hc }
}

/// OpenRatSLAM's relaxation with 20 and 2 000 passes (and online, up to 3 000 experiences); returns the
/// best RMSE.
fn relaxation_rows(p: &Problem, n: usize) -> f64 {
    let mut best = f64::INFINITY;
    for passes in [20usize, 2000] {
        let mut r = p.graph.clone();
        let t = Instant::now();
        relax(&mut r, passes, 0.5);
        let secs = t.elapsed().as_secs_f64();
        let rmse = aligned_rmse(&r.poses, &p.truth);
        best = best.min(rmse);
        println!("{:28} {:8.2} ms  RMSE {rmse:.4} m", format!("relaxation {passes} passes"), secs * 1e3);
    }
    if n <= 3_000 {
        let (online, t_on) = relax_online(p);
        let rmse_on = aligned_rmse(&online, &p.truth);
        best = best.min(rmse_on);
        println!("relaxation online            {:8.2} ms total over {n} actions  RMSE {rmse_on:.4} m", t_on * 1e3);
    }
    best
}

/// The ratios and the targets of one graph size.
fn verdicts(n: usize, r: &LmRows, best_relax: f64) {
    println!(
        "ratios: warm/cold {:.3} wall, {:.3} CPU; cold vs Huber only {:.3} wall; RMSE with/without wrong LC {:.3} (Huber only {:.3}); LM RMSE / best relaxation {:.3}",
        r.warm.0 / r.cold.0,
        r.warm.1 / r.cold.1,
        r.cold.0 / r.huber.0,
        r.rmse_lm / r.rmse_clean,
        r.rmse_h / r.rmse_hc,
        r.rmse_lm / best_relax
    );
    if let Some(limit) = match n {
        1_000 => Some(8.0),
        10_000 => Some(300.0),
        _ => None,
    } {
        println!(
            "target: cold <= {limit} ms: wall {}, CPU {}",
            verdict(r.cold.0 * 1e3 <= limit),
            verdict(r.cold.1 * 1e3 <= limit)
        );
    }
    println!(
        "target: warm <= 0.20 cold: wall {}, CPU {}",
        verdict(r.warm.0 <= 0.2 * r.cold.0),
        verdict(r.warm.1 <= 0.2 * r.cold.1)
    );
    println!("target: RMSE with wrong LC <= 1.5 x without: {}", verdict(r.rmse_lm <= 1.5 * r.rmse_clean));
}

fn main() {
    // the map's defaults: Huber δ = 0.05, DCS Φ on loop closures, Ω = diag(1, 1, 10)
    // `EXPMAP_PHI` overrides `dcs_phi`
    let mut lm = Params::default().solver();
    if let Some(v) = std::env::var("EXPMAP_PHI").ok().and_then(|v| v.parse().ok()) {
        lm.dcs_phi = v;
    }
    let settings = Settings {
        lm,
        huber: SolverParams { dcs_phi: 0.0, ..lm },
        ls: SolverParams { loss: Loss::Trivial, dcs_phi: 0.0, ..lm },
    };
    println!(
        "expmap solve benchmark ({} experiences a lap; times are medians, wall (thread CPU); RMSE after SE(2) alignment; DCS Φ = {})",
        PER_LAP, lm.dcs_phi
    );
    for (n, reps) in [(1_000usize, 9usize), (3_000, 5), (10_000, 3)] {
        let p = generate(n, 7 + n as u64);
        let g = &p.graph;
        let n_closures = g.edges.len() - (n - 1);
        println!(
            "\n== {n} experiences, {} links ({} loop closures = {:.1} %, {} wrong)",
            g.edges.len(),
            n_closures,
            100.0 * n_closures as f64 / n as f64,
            p.wrong
        );
        println!("dead reckoning               RMSE {:8.4} m", aligned_rmse(&g.poses, &p.truth));
        let rows = lm_rows(&p, &settings, reps);
        let best_relax = relaxation_rows(&p, n);
        verdicts(n, &rows, best_relax);
    }
}
