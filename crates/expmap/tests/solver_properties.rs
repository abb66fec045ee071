//! Property tests of the pose-graph solver on random graphs: what any correct least-squares solver of the
//! SE(2) residual (Eq. (9)) must do, whatever the graph.
//!
//! - a consistent graph (measurements made from one set of true poses) is solved to zero cost and to
//!   those poses, from a perturbed start;
//! - reversing an edge (measuring `j → i` instead of `i → j`, its information carried over) changes
//!   neither the optimum nor its cost, up to the second order in the residual by which the two SE(2)
//!   residuals differ (exactly, on a consistent graph);
//! - the cost never rises, and a solve from the optimum stays there.
use cogmap_core::Pose2;
use cogmap_expmap::{solve, Edge, Loss, PoseGraph, SolverParams};
use proptest::prelude::*;

/// Least squares without kernels or guard, converged tightly (the properties are of the optimum), every
/// step re-linearised (chord steps, the map's warm-start shortcut, converge only linearly from afar).
fn least_squares() -> SolverParams {
    SolverParams {
        loss: Loss::Trivial,
        chord_steps: false,
        dcs_phi: 0.0,
        max_iterations: 200,
        function_tolerance: 1e-14,
        gradient_tolerance: 1e-12,
        parameter_tolerance: 1e-12,
        ..SolverParams::default()
    }
}

/// A random walk of `n` poses (steps of 0.1–0.5 m, turns up to ±1 rad) and `loops` extra edges between
/// random earlier poses, every measurement exact; the information is diagonal and differs per edge.
fn graph(n: usize, steps: &[(f64, f64)], loops: &[(usize, usize)], weights: &[f64]) -> PoseGraph {
    let mut poses = vec![Pose2::new(0.0, 0.0, 0.0)];
    for k in 1..n {
        let (d, turn) = steps[k % steps.len()];
        poses.push(poses[k - 1].compose(&Pose2::new(d, 0.0, turn)));
    }
    let info = |k: usize| {
        let w = weights[k % weights.len()];
        [[w, 0.0, 0.0], [0.0, 2.0 * w, 0.0], [0.0, 0.0, 5.0 * w]]
    };
    let mut pairs: Vec<(usize, usize)> = (1..n).map(|k| (k - 1, k)).collect();
    pairs.extend(loops.iter().map(|&(a, b)| (a % n, b % n)).filter(|(a, b)| a != b));
    let edges = pairs
        .iter()
        .enumerate()
        .map(|(k, &(i, j))| Edge {
            from: i,
            to: j,
            delta: poses[i].between(&poses[j]),
            information: info(k),
            offset: None,
        })
        .collect();
    PoseGraph { poses, ids: Vec::new(), edges, fixed: 0 }
}

/// The poses perturbed by up to `scale` (m, rad), the fixed pose kept.
fn perturbed(g: &PoseGraph, noise: &[(f64, f64, f64)], scale: f64) -> PoseGraph {
    let mut out = g.clone();
    for (k, p) in out.poses.iter_mut().enumerate().skip(1) {
        let (a, b, c) = noise[k % noise.len()];
        *p = Pose2::new(p.x + scale * a, p.y + scale * b, p.theta + 0.3 * scale * c);
    }
    out
}

fn max_pose_error(a: &[Pose2], b: &[Pose2]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(p, q)| (p.x - q.x).hypot(p.y - q.y).max(cogmap_core::angle::signed_delta(p.theta, q.theta).abs()))
        .fold(0.0, f64::max)
}

/// A random graph: poses, steps `(d, turn)`, extra edges, per-edge weights, start perturbations.
type Walk = (usize, Vec<(f64, f64)>, Vec<(usize, usize)>, Vec<f64>, Vec<(f64, f64, f64)>);

fn walk() -> impl Strategy<Value = Walk> {
    (
        5usize..60,
        prop::collection::vec((0.1f64..0.5, -1.0f64..1.0), 1..20),
        prop::collection::vec((0usize..60, 0usize..60), 0..15),
        prop::collection::vec(1.0f64..1000.0, 1..10),
        prop::collection::vec((-1.0f64..1.0, -1.0f64..1.0, -1.0f64..1.0), 1..20),
    )
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 64, ..ProptestConfig::default() })]

    #[test]
    fn a_consistent_graph_is_solved_to_its_true_poses((n, steps, loops, weights, noise) in walk()) {
        let truth = graph(n, &steps, &loops, &weights);
        let mut g = perturbed(&truth, &noise, 0.05);
        let start = g.cost(Loss::Trivial);
        let r = solve(&mut g, &least_squares());
        prop_assert!(r.final_cost <= start + 1e-12, "cost rose: {start} -> {}", r.final_cost);
        prop_assert!(r.final_cost < 1e-12, "not at the zero-cost optimum: {r:?}");
        let e = max_pose_error(&g.poses, &truth.poses);
        prop_assert!(e < 1e-6, "{e} from the true poses after {r:?}");
    }

    #[test]
    fn reversing_an_edge_changes_neither_the_optimum_nor_its_cost(
        (n, steps, loops, weights, noise) in walk(),
        which in 0usize..100,
        bias in (-0.01f64..0.01, -0.01f64..0.01, -0.01f64..0.01),
    ) {
        // make the graph inconsistent (one measurement off) so the optimum has a cost to compare
        let mut g = graph(n, &steps, &loops, &weights);
        let k = which % g.edges.len();
        let d = g.edges[k].delta;
        g.edges[k].delta = Pose2::new(d.x + bias.0, d.y + bias.1, d.theta + bias.2);
        let mut reversed = g.clone();
        let e = g.edges[k];
        // the inverse measurement and Ω in the new from-frame: to first order the residual of i → j is
        // r = −B·r' with r' the residual of j → i and B = [[R(δθ), J·δt], [0, 1]] (J the 90° turn), so
        // rᵀΩr = r'ᵀ·BᵀΩB·r'
        let inv = e.delta.between(&Pose2::new(0.0, 0.0, 0.0));
        let (s, c) = e.delta.theta.sin_cos();
        let b = [[c, -s, -e.delta.y], [s, c, e.delta.x], [0.0, 0.0, 1.0]];
        let mut info = [[0.0; 3]; 3];
        for (r, row) in info.iter_mut().enumerate() {
            for (q, v) in row.iter_mut().enumerate() {
                *v = (0..3).map(|u| (0..3).map(|w| b[u][r] * e.information[u][w] * b[w][q]).sum::<f64>()).sum();
            }
        }
        reversed.edges[k] = Edge { from: e.to, to: e.from, delta: inv, information: info, offset: None };
        let start = perturbed(&g, &noise, 0.02);
        let (mut one, mut other) = (start.clone(), start);
        other.edges = reversed.edges.clone();
        let (r1, r2) = (solve(&mut one, &least_squares()), solve(&mut other, &least_squares()));
        let e = max_pose_error(&one.poses, &other.poses);
        prop_assert!(e < 1e-3, "optima {e} apart: {r1:?} / {r2:?}");
        let (c1, c2) = (r1.final_cost, r2.final_cost);
        prop_assert!((c1 - c2).abs() <= 1e-2 * c1.max(1e-9), "costs {c1} vs {c2}");
        // consistent again: both directions reach the true poses exactly
        let truth = graph(n, &steps, &loops, &weights);
        let mut exact = perturbed(&truth, &noise, 0.05);
        let t = truth.edges[k];
        let inv = t.delta.between(&Pose2::new(0.0, 0.0, 0.0));
        exact.edges[k] = Edge { from: t.to, to: t.from, delta: inv, information: info, offset: None };
        let r = solve(&mut exact, &least_squares());
        let e = max_pose_error(&exact.poses, &truth.poses);
        prop_assert!(r.final_cost < 1e-12 && e < 1e-6, "{e} from the truth with edge {k} reversed: {r:?}");
    }

    #[test]
    fn a_solve_from_the_optimum_stays_there(
        (n, steps, loops, weights, _noise) in walk(),
        bias in (-0.1f64..0.1, -0.1f64..0.1, -0.1f64..0.1),
    ) {
        let mut g = graph(n, &steps, &loops, &weights);
        for (k, e) in g.edges.iter_mut().enumerate().filter(|(k, _)| k % 3 == 0) {
            let f = k as f64 / 7.0;
            e.delta = Pose2::new(e.delta.x + bias.0 * f.sin(), e.delta.y + bias.1 * f.cos(), e.delta.theta + bias.2);
        }
        solve(&mut g, &least_squares());
        let optimum = g.clone();
        let r = solve(&mut g, &least_squares());
        prop_assert!(r.final_cost <= r.initial_cost + 1e-12, "{r:?}");
        let e = max_pose_error(&g.poses, &optimum.poses);
        prop_assert!(e < 1e-6, "moved {e} from its own optimum: {r:?}");
    }

    #[test]
    fn chord_steps_reach_the_same_optimum((n, steps, loops, weights, noise) in walk()) {
        let truth = graph(n, &steps, &loops, &weights);
        let mut g = perturbed(&truth, &noise, 0.05);
        let r = solve(&mut g, &SolverParams { chord_steps: true, ..least_squares() });
        let e = max_pose_error(&g.poses, &truth.poses);
        prop_assert!(r.final_cost < 1e-12 && e < 1e-6, "{e} from the true poses: {r:?}");
    }
}
