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
use cogmap_expmap::consistency::{self, CheckParams};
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

/// One robust setting of the table: a kernel, whether it is graduated, and the closure checks.
struct Setting {
    name: String,
    params: SolverParams,
    graduated: bool,
    check: Option<CheckParams>,
}

/// The result of one setting on one case: the solved graph, the report, the rejections (per edge),
/// the closures the arrival / pairwise tests rejected and the solve brought back, and the times.
struct Outcome {
    graph: PoseGraph,
    report: SolveReport,
    rejected: Vec<bool>,
    checks: [usize; 4],
    times: [f64; 3],
}

fn run(case: &Case, s: &Setting, reps: usize) -> Outcome {
    let mut times = Vec::new();
    let mut out = None;
    for _ in 0..reps.max(1) {
        let mut g = case.graph.clone();
        let t = std::time::Instant::now();
        let (r, rejected, checks) = if let Some(cp) = &s.check {
            let (r, c) = Solver::new().solve_checked(&mut g, &s.params, cp, &mut |_| {});
            (r, consistency::rejected(&g, &s.params, &c), c.counts())
        } else if s.graduated {
            let r = Solver::new().solve_graduated(&mut g, &s.params, &mut |_| {});
            (r, rejected_closures(&g, &s.params), [0; 4])
        } else {
            let r = Solver::new().solve(&mut g, &s.params);
            (r, rejected_closures(&g, &s.params), [0; 4])
        };
        times.push(t.elapsed().as_secs_f64());
        out = Some((g, r, rejected, checks));
    }
    times.sort_by(f64::total_cmp);
    let (graph, report, rejected, checks) = out.expect("reps ≥ 1");
    Outcome { graph, report, rejected, checks, times: [times[0], times[times.len() / 2], times[times.len() - 1]] }
}

/// Least squares on the odometry and the closures labelled correct only, its ATE, and the χ² of every
/// closure labelled wrong against that solution (the arrival test's readmission χ², 3 dof): how many
/// a graph-only test at χ²(3) 0.999 could tell from the correct ones; then the joint χ² of the others
/// (twice the cost increase when all are added to the correct-only least squares) and the best F1 of a
/// method that accepts them.
fn labelled_correct_only(case: &Case, base: &SolverParams) {
    use std::collections::HashMap;
    if case.labels.is_empty() {
        return;
    }
    let label: HashMap<(u32, u32), bool> = case.labels.iter().map(|&(ij, c)| (ij, c)).collect();
    let closure = case.graph.loop_closures();
    let is_wrong = |k: usize| {
        let e = &case.graph.edges[k];
        let ij = (case.graph.id(e.from), case.graph.id(e.to));
        closure[k] && label.get(&ij).or(label.get(&(ij.1, ij.0))).is_some_and(|&c| !c)
    };
    let wrong: Vec<usize> = (0..case.graph.edges.len()).filter(|&k| is_wrong(k)).collect();
    let mut correct = case.graph.clone();
    correct.edges = (0..case.graph.edges.len()).filter(|&k| !is_wrong(k)).map(|k| case.graph.edges[k]).collect();
    let candidates: Vec<_> = wrong.iter().map(|&k| case.graph.edges[k]).collect();
    let Some(chi2) = consistency::chi2_against_solution(&mut correct, base, &candidates) else { return };
    let ate = truth::ate(&correct, &case.gt).map_or("—".into(), |(a, _)| format!("{a:.3} m"));
    let below = chi2.iter().filter(|&&c| c <= consistency::CHI2_3_999).count();
    println!(
        "{}: correct closures only, least squares: ATE {ate}; {} closures labelled wrong, {below} of them with χ² ≤ {} against that solution",
        case.name,
        wrong.len(),
        consistency::CHI2_3_999
    );
    // the wrong closures each consistent with the correct-only solution, added all together
    let group: Vec<usize> =
        wrong.iter().zip(&chi2).filter(|(_, &c)| c <= consistency::CHI2_3_999).map(|(&k, _)| k).collect();
    let recall = (wrong.len() - group.len()) as f64 / wrong.len().max(1) as f64;
    let f1_bound = 2.0 * recall / (1.0 + recall);
    let plain = SolverParams { loss: Loss::Trivial, dcs_phi: 0.0, ..*base };
    let cost = |g: &mut PoseGraph| Solver::new().solve(g, &plain).final_cost;
    let c0 = cost(&mut correct.clone());
    let mut with_group = correct.clone();
    with_group.edges.extend(group.iter().map(|&k| case.graph.edges[k]));
    let c1 = cost(&mut with_group);
    let ate_group = truth::ate(&with_group, &case.gt).map_or("—".into(), |(a, _)| format!("{a:.3} m"));
    println!(
        "{}: those {} together: joint χ² {:.1} ({} dof); with them added: ATE {ate_group}; best F1 of a method that accepts them: {:.3}",
        case.name,
        group.len(),
        2.0 * (c1 - c0),
        3 * group.len(),
        f1_bound
    );
}

/// The settings of the table: `none`, `dcs`, `gnc` and `gnc` with the closure checks at the default
/// thresholds; with `COGMAP_CHECK_SWEEP` set, `gnc` with the checks at every χ² quantile of the sweep.
fn settings(base: SolverParams) -> Vec<Setting> {
    let dcs = SolverParams { dcs_phi: DCS_PHI, ..base };
    let plain = |name: &str, params, graduated| Setting { name: name.into(), params, graduated, check: None };
    let mut out = vec![plain("none", base, false), plain("dcs", dcs, false), plain("gnc", dcs, true)];
    let checked = |name: String, check| Setting { name, params: dcs, graduated: true, check: Some(check) };
    if std::env::var_os("COGMAP_CHECK_SWEEP").is_some() {
        // χ²(3) quantiles 0.95, 0.99, 0.999, 0.9999
        for chi2 in [7.815, 11.345, 16.266, 21.108] {
            out.push(checked(format!("gnc+check χ² {chi2}"), CheckParams { chi2, pair_chi2: chi2 }));
        }
    } else {
        out.push(checked("gnc+check".into(), CheckParams::default()));
    }
    out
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
    println!("graphs from {}; times min / median / max of {reps} fresh solves (checks included)", dir.display());
    println!(
        "| graph | setting | poses | edges | final cost | iterations | termination | time ms | ATE m | rejected (χ² / pairs / back / estimate) | precision | recall | F1 |"
    );
    println!("|---|---|---|---|---|---|---|---|---|---|---|---|---|");
    let only = std::env::var("COGMAP_GRAPH").ok();
    for case in cases.iter().filter(|c| c.name.starts_with("bovisa")) {
        labelled_correct_only(case, &base);
    }
    for case in cases.iter().filter(|c| only.as_ref().is_none_or(|o| c.name.contains(o.as_str()))) {
        for s in settings(base) {
            let o = run(case, &s, reps);
            let ate = truth::ate(&o.graph, &case.gt).map_or("—".into(), |(a, _)| format!("{a:.4}"));
            let score = ClosureScore::new(&o.graph, &o.rejected, &case.labels);
            let (p, rc, f1) = if case.labels.is_empty() {
                ("—".into(), "—".into(), "—".into())
            } else {
                (format!("{:.3}", score.precision()), format!("{:.3}", score.recall()), format!("{:.3}", score.f1()))
            };
            let [c2, pairs, back, est] = o.checks;
            println!(
                "| {} | {} | {} | {} | {:.6} | {} | {:?} | {:.1} / {:.1} / {:.1} | {ate} | {} ({c2} / {pairs} / {back} / {est}) | {p} | {rc} | {f1} |",
                case.name,
                s.name,
                o.graph.poses.len(),
                o.graph.edges.len(),
                o.report.final_cost,
                o.report.iterations,
                o.report.termination,
                o.times[0] * 1e3,
                o.times[1] * 1e3,
                o.times[2] * 1e3,
                o.rejected.iter().filter(|&&r| r).count(),
            );
        }
    }
}
