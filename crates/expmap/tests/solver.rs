//! Solver invariants on random pose graphs (seeded, many cases each), and byte-identical results on an
//! idle and a loaded machine.
mod common;
use cogmap_core::{angle, Pose2};
use cogmap_expmap::{g2o, Edge, Loss, PoseGraph, Solver, SolverParams};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// A random graph: a chain of `n` poses with random steps, random extra edges, anisotropic
/// information; measurements exact (taken from `truth`) when `exact`, noisy otherwise; poses
/// perturbed from the truth.
fn random_graph(rng: &mut ChaCha8Rng, n: usize, exact: bool) -> (PoseGraph, Vec<Pose2>) {
    let mut truth = vec![Pose2::default()];
    for _ in 1..n {
        let step = Pose2::new(rng.gen_range(0.2..1.0), rng.gen_range(-0.3..0.3), rng.gen_range(-0.8..0.8));
        let last = *truth.last().expect("non-empty");
        truth.push(last.compose(&step));
    }
    let info = |rng: &mut ChaCha8Rng| {
        let (a, b, c): (f64, f64, f64) =
            (rng.gen_range(1.0..50.0), rng.gen_range(1.0..50.0), rng.gen_range(1.0..100.0));
        let xy = rng.gen_range(-0.5..0.5) * (a * b).sqrt();
        [[a, xy, 0.0], [xy, b, 0.0], [0.0, 0.0, c]]
    };
    let noise = |rng: &mut ChaCha8Rng, p: Pose2| {
        if exact {
            p
        } else {
            Pose2::new(
                p.x + rng.gen_range(-0.05..0.05),
                p.y + rng.gen_range(-0.05..0.05),
                p.theta + rng.gen_range(-0.05..0.05),
            )
        }
    };
    let mut edges = Vec::new();
    for k in 1..n {
        let d = noise(rng, truth[k - 1].between(&truth[k]));
        edges.push(Edge { from: k - 1, to: k, delta: d, information: info(rng), offset: None });
    }
    for _ in 0..n / 3 {
        let (i, j) = (rng.gen_range(0..n), rng.gen_range(0..n));
        if i.abs_diff(j) > 1 {
            let d = noise(rng, truth[i].between(&truth[j]));
            edges.push(Edge { from: i, to: j, delta: d, information: info(rng), offset: None });
        }
    }
    let poses = truth
        .iter()
        .enumerate()
        .map(|(k, p)| {
            let s = if k == 0 { 0.0 } else { 0.15 };
            Pose2::new(
                p.x + rng.gen_range(-s..=s),
                p.y + rng.gen_range(-s..=s),
                angle::wrap_pi(p.theta + rng.gen_range(-s..=s)),
            )
        })
        .collect();
    (PoseGraph { poses, edges, ..Default::default() }, truth)
}

fn plain() -> SolverParams {
    SolverParams {
        loss: Loss::Trivial,
        dcs_phi: 0.0,
        max_iterations: 100,
        chord_steps: false,
        ..SolverParams::default()
    }
}

#[test]
fn a_graph_of_exact_measurements_converges_to_zero_cost() {
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    for case in 0..40 {
        let n = rng.gen_range(3..40);
        let (mut g, truth) = random_graph(&mut rng, n, true);
        let r = Solver::new().solve(&mut g, &plain());
        assert!(r.final_cost < 1e-12 * r.initial_cost.max(1.0), "case {case} (n {n}): {r:?}");
        assert!(r.termination.converged(), "case {case}: {r:?}");
        for (p, t) in g.poses.iter().zip(&truth) {
            assert!((p.x - t.x).abs() < 1e-5 && (p.y - t.y).abs() < 1e-5, "case {case}: {p:?} vs {t:?}");
        }
    }
}

#[test]
fn the_cost_never_increases_on_accepted_steps_and_the_report_is_consistent() {
    let mut rng = ChaCha8Rng::seed_from_u64(2);
    for case in 0..40 {
        let n = rng.gen_range(3..60);
        let (mut g, _) = random_graph(&mut rng, n, false);
        let params = if case % 2 == 0 { plain() } else { SolverParams { dcs_phi: 2.0, ..plain() } };
        let mut costs = vec![];
        let r = Solver::new().solve_observed(&mut g, &params, &mut |p| {
            if p.accepted {
                costs.push(p.cost);
            }
        });
        let mut last = r.initial_cost;
        for &c in &costs {
            assert!(c <= last, "case {case}: accepted cost {c} after {last}");
            last = c;
        }
        assert_eq!(costs.len(), r.accepted, "case {case}: {r:?}");
        assert!(r.final_cost <= r.initial_cost, "case {case}: {r:?}");
        assert!((r.final_cost - last).abs() <= 1e-12 * last.max(1.0), "case {case}: {r:?}");
    }
}

#[test]
fn the_same_input_gives_byte_identical_output_on_an_idle_and_a_loaded_machine() {
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let (g, _) = random_graph(&mut rng, 3000, false);
    let solve_to_bytes = || {
        let mut g = g.clone();
        let r = Solver::new().solve(&mut g, &SolverParams { dcs_phi: 2.0, ..plain() });
        let mut out = Vec::new();
        g2o::write(&g, &mut out).expect("write to memory");
        (out, r.iterations, r.termination)
    };
    let idle = solve_to_bytes();
    let loaded = common::with_busy_threads(solve_to_bytes);
    assert!(idle.1 > 1, "the solve iterates: {:?}", (idle.1, idle.2));
    assert_eq!((idle.1, idle.2), (loaded.1, loaded.2));
    assert!(idle.0 == loaded.0, "the g2o output differs between idle and loaded runs");
}

/// M3500 (the field's standard 2-D pose graph) from its odometry initialisation. The graph is not in the
/// repository: it is read from `COGMAP_GRAPHS`, default `shared/data/graphs` beside the repository (as CI lays
/// it out); the test fails, never skips, when it is missing.
#[test]
fn m3500_reaches_the_ceres_cost_in_at_most_25_iterations() {
    let dir = std::env::var_os("COGMAP_GRAPHS").map_or_else(
        || std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../../shared/data/graphs"),
        std::path::PathBuf::from,
    );
    let path = dir.join("m3500.g2o");
    let f = std::fs::File::open(&path).unwrap_or_else(|e| {
        panic!("{}: {e} (set COGMAP_GRAPHS to the folder of the shared pose graphs)", path.display())
    });
    let mut g = g2o::read(std::io::BufReader::new(f)).expect("m3500.g2o parses");
    let params = SolverParams { initial_trust_region_radius: 1e8, ..plain() };
    let r = Solver::new().solve(&mut g, &params);
    // Ceres 2.1 LM: 68.956 (reference of the graph's README)
    assert!((r.final_cost - 68.956).abs() <= 1e-3, "{r:?}");
    assert!(r.iterations <= 25 && r.termination.converged(), "{r:?}");
}
