//! The back end on the field's 2-D pose graphs and on synthetic laps, in whitened (χ²) units.
//!
//! For each graph in the shared graph directory (`COGMAP_GRAPHS`, default `shared/data/graphs` beside the repository,
//! read at run time: `m3500.g2o`, `bovisa04.g2o`, `bovisa06.g2o` with their `*.gt.csv` and
//! `*.closures.csv`) and for synthetic laps of 1 000 / 3 000 / 10 000 poses (odometry σ = 1 cm /
//! 0.01 rad, 8 % loop closures σ = 5 mm / 5 mrad, information = the true inverse covariances; clean and
//! with 0.2 % gross wrong closures), it prints, per robust kernel (`none` and the default DCS):
//! final cost, iterations, termination, time (min / median / max over `REPS` runs of a fresh solver),
//! ATE against the ground truth and the rejected closures' precision / recall / F1 against the labels.
//!
//! Run: `cargo bench -p cogmap-expmap --bench graphs` (`COGMAP_BENCH_REPS` sets the repeats, default 5).
use cogmap_expmap::truth::{self, ClosureScore};
use cogmap_expmap::{g2o, rejected_closures, Loss, PoseGraph, SolveReport, Solver, SolverParams};
use std::io::BufReader;
use std::path::{Path, PathBuf};

mod laps;

/// DCS Φ of the default robust setting, χ² (as `cogmap optimize --robust dcs`).
const DCS_PHI: f64 = 5.0;

struct Case {
    name: String,
    graph: PoseGraph,
    gt: Vec<(u32, f64, f64)>,
    labels: Vec<truth::ClosureLabel>,
}

fn graphs_dir() -> PathBuf {
    std::env::var_os("COGMAP_GRAPHS").map_or_else(
        || std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../../shared/data/graphs"),
        PathBuf::from,
    )
}

fn open(p: &Path) -> Option<BufReader<std::fs::File>> {
    std::fs::File::open(p).ok().map(BufReader::new)
}

fn load(dir: &Path, name: &str) -> Option<Case> {
    let graph = match open(&dir.join(format!("{name}.g2o"))).map(g2o::read) {
        Some(Ok(g)) => g,
        Some(Err(e)) => {
            eprintln!("{name}: {e}");
            return None;
        }
        None => {
            eprintln!("{name}: not found in {}", dir.display());
            return None;
        }
    };
    let gt = open(&dir.join(format!("{name}.gt.csv"))).and_then(|r| truth::read_positions(r).ok()).unwrap_or_default();
    let labels = open(&dir.join(format!("{name}.closures.csv")))
        .and_then(|r| truth::read_closure_labels(r).ok())
        .unwrap_or_default();
    Some(Case { name: name.into(), graph, gt, labels })
}

/// The laps graph ([`laps`]) with information = the true inverse covariances; `wrong` adds 0.2 % gross
/// wrong closures.
fn synthetic(n: usize, wrong: bool, seed: u64) -> Case {
    let info = |s: f64| [[1.0 / (s * s), 0.0, 0.0], [0.0, 1.0 / (s * s), 0.0], [0.0, 0.0, 1.0 / (s * s)]];
    let n_wrong = if wrong { ((0.002 * n as f64).round() as usize).max(1) } else { 0 };
    let g = laps::laps(n, seed, n_wrong, info);
    let edge = |k: usize| (g.graph.edges[k].from as u32, g.graph.edges[k].to as u32);
    let labels = g.closures.iter().map(|&(k, right)| (edge(k), right)).collect();
    let gt = g.truth.iter().enumerate().map(|(k, p)| (k as u32, p.x, p.y)).collect();
    let name = format!("synthetic {}k{}", n / 1000, if wrong { " +0.2% wrong" } else { " clean" });
    Case { name, graph: g.graph, gt, labels }
}

fn run(case: &Case, params: &SolverParams, graduated: bool, reps: usize) -> (PoseGraph, SolveReport, [f64; 3]) {
    let mut times = Vec::new();
    let mut out = None;
    for _ in 0..reps.max(1) {
        let mut g = case.graph.clone();
        let r = if graduated {
            Solver::new().solve_graduated(&mut g, params, &mut |_| {})
        } else {
            Solver::new().solve(&mut g, params)
        };
        times.push(r.seconds);
        out = Some((g, r));
    }
    times.sort_by(f64::total_cmp);
    let (g, r) = out.expect("reps ≥ 1");
    (g, r, [times[0], times[times.len() / 2], times[times.len() - 1]])
}

fn main() {
    let reps: usize = std::env::var("COGMAP_BENCH_REPS").ok().and_then(|v| v.parse().ok()).unwrap_or(5);
    let dir = graphs_dir();
    let mut cases: Vec<Case> = ["m3500", "bovisa04", "bovisa06"].iter().filter_map(|n| load(&dir, n)).collect();
    for n in [1000, 3000, 10000] {
        cases.push(synthetic(n, false, 7));
        cases.push(synthetic(n, true, 7));
    }
    let base = SolverParams {
        loss: Loss::Trivial,
        dcs_phi: 0.0,
        max_iterations: 100,
        max_seconds: 600.0,
        initial_trust_region_radius: 1e8,
        chord_steps: false,
        ..SolverParams::default()
    };
    let dcs = SolverParams { dcs_phi: DCS_PHI, ..base };
    let kernels = [("none", base, false), ("dcs", dcs, false), ("gnc", dcs, true)];
    println!("graphs from {}; times min / median / max of {reps} fresh solves", dir.display());
    println!(
        "| graph | kernel | poses | edges | final cost | iterations | termination | time ms | ATE m | rejected | precision | recall | F1 |"
    );
    println!("|---|---|---|---|---|---|---|---|---|---|---|---|---|");
    for case in &cases {
        for (kname, params, graduated) in &kernels {
            let (g, r, t) = run(case, params, *graduated, reps);
            let ate = truth::ate(&g, &case.gt).map_or("—".into(), |(a, _)| format!("{a:.4}"));
            let rejected = rejected_closures(&g, params);
            let score = ClosureScore::new(&g, &rejected, &case.labels);
            let (p, rc, f1) = if case.labels.is_empty() {
                ("—".into(), "—".into(), "—".into())
            } else {
                (format!("{:.3}", score.precision()), format!("{:.3}", score.recall()), format!("{:.3}", score.f1()))
            };
            println!(
                "| {} | {kname} | {} | {} | {:.6} | {} | {:?} | {:.1} / {:.1} / {:.1} | {ate} | {} | {p} | {rc} | {f1} |",
                case.name,
                g.poses.len(),
                g.edges.len(),
                r.final_cost,
                r.iterations,
                r.termination,
                t[0] * 1e3,
                t[1] * 1e3,
                t[2] * 1e3,
                r.rejected_closures,
            );
        }
    }
}
