//! Sparse Levenberg–Marquardt over a sparse Cholesky factorisation (faer, AMD ordering): the solver of
//! the map objective, Eq. (8) of Zeng et al., on any 2-D pose graph.
//!
//! Each iteration solves the damped normal equations
//!
//! ```text
//! (H + D/μ) δ = −g,   H = Σ ρ'·Jᵀ Ω J,   g = Σ ρ'·Jᵀ Ω r,   D = clamp(diag H, 1e-6, 1e32)
//! ```
//!
//! (the IRLS form Ceres uses for robust losses), with the analytic Jacobians of the standard SE(2)
//! residual of Eq. (9), the pose of `j` in the frame of `i` minus the measurement
//! ([`Edge::residual`]); `Ω` is the edge's full information matrix in the from-frame, so `rᵀΩr` is in
//! whitened (χ²) units. The fixed pose's columns are dropped. The trust radius `μ` follows Ceres'
//! `LevenbergMarquardtStrategy`: start at `1e4` (a warm solve of the last converged objective: at the
//! kept factorisation's `μ` when larger); on a step with gain ratio `ρ > 1e-3`,
//! `μ ← μ / max(1/3, 1 − (2ρ − 1)³)`, otherwise `μ ← μ / ν`, `ν ← 2ν`. Every accepted step
//! re-linearises (no stale Jacobians: the iteration counts are Ceres'). The solve ends by Ceres'
//! function, gradient and parameter tolerances or `max_iterations`; wall-clock time never decides a
//! result (`max_seconds` is a reported safety net).
//!
//! `ρ'` is the per-edge loss's: Huber, and on loop closures the DCS guard on top ([`dcs`](crate::dcs)).
//!
//! The sparsity pattern of `H` (upper triangle, 3×3 blocks) and its symbolic factorisation are built once
//! per pattern ([`Solver`] keeps them between solves, and keeps the block AMD ordering while the graph
//! grows).
//!
//! A graph that grew since the last factorisation by up to 32 poses and links touching up to 16 of the
//! old poses (the online map between two factorisations: new experiences placed by odometry and their
//! loop closures) is solved without a new pattern: with `x` the old variables and `y` the new ones, the
//! appended links add `E = Σ J_cᵀ W J_c`; eliminating `y` leaves the kept factorisation `A` plus a
//! dense term `P F Pᵀ` on the touched old blocks (`F = E_xx − E_xy E_yy⁻¹ E_yx`), whose step follows
//! from the Woodbury identity `(A + P F Pᵀ)⁻¹ = A⁻¹ − Z (I + F·PᵀZ)⁻¹ F·PᵀA⁻¹` (`Z = A⁻¹P`, kept per
//! touched block with the factorisation: no `F⁻¹`); these are chord steps under the same acceptance,
//! and a poor one, or one that converges slowly (a cost decrease above a quarter of the step before),
//! hands over to a fresh factorisation of the grown pattern ([`Solver::solve`]). The same rate test ends
//! a run of chord steps in the Levenberg–Marquardt loop, warm or cold.
mod linear;
mod lm;
mod low_rank;
mod pattern;
mod step;

use crate::graph::{loop_closures, Edge, PoseGraph};
use crate::params::{Backend, SolverParams};
use cogmap_core::Pose2;
use linear::Kernel;
pub use lm::Progress;
use pattern::Pattern;
use serde::{Deserialize, Serialize};
use std::time::Instant;
use step::Work;

/// Why a solve stopped.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Termination {
    /// `|Δcost| ≤ function_tolerance · cost`.
    FunctionTolerance,
    /// `max |g| ≤ gradient_tolerance`.
    GradientTolerance,
    /// `‖δ‖ ≤ parameter_tolerance · (‖x‖ + parameter_tolerance)`.
    ParameterTolerance,
    /// `max_iterations` reached.
    MaxIterations,
    /// `max_seconds` passed.
    TimeBudget,
    /// The trust region shrank below `1e-32` (no step decreases the cost).
    TrustRegionCollapsed,
    /// Nothing to optimise (no free pose or no edge).
    Empty,
    /// The graph failed [`PoseGraph::validate`] (an edge to a missing pose, a non-finite value); nothing
    /// was changed.
    InvalidGraph,
    /// The relaxation back end ran its fixed number of passes.
    Passes,
}

/// What one optimisation did.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SolveReport {
    /// LM iterations (linear solves, accepted or not), or relaxation passes.
    pub iterations: usize,
    /// Of `iterations`: numeric factorisations (the others are chord steps that reuse the last one).
    #[serde(default)]
    pub factorizations: usize,
    /// Accepted LM steps.
    pub accepted: usize,
    /// Objective `½ Σ ρ(‖f‖²)` before.
    pub initial_cost: f64,
    /// Objective after.
    pub final_cost: f64,
    /// Wall-clock seconds, including building the sparsity pattern.
    pub seconds: f64,
    /// Of `seconds`: building the sparsity pattern, AMD ordering and symbolic factorisation (0 when the
    /// cached pattern was reused).
    pub symbolic_seconds: f64,
    /// Of `seconds`: numeric factorisations and triangular solves.
    pub factor_seconds: f64,
    /// The back end that ran.
    pub backend: Backend,
    /// Why it stopped.
    pub termination: Termination,
    /// Loop closures the robust kernel rejects at the result ([`rejected_closures`]).
    #[serde(default)]
    pub rejected_closures: usize,
}

impl SolveReport {
    /// A report of nothing done yet (costs NaN, [`Termination::Empty`]).
    pub fn empty() -> SolveReport {
        SolveReport {
            iterations: 0,
            factorizations: 0,
            accepted: 0,
            initial_cost: f64::NAN,
            final_cost: f64::NAN,
            seconds: 0.0,
            symbolic_seconds: 0.0,
            factor_seconds: 0.0,
            backend: Backend::HuberLm,
            termination: Termination::Empty,
            rejected_closures: 0,
        }
    }

    /// Whether the solve stopped before any step because the graph was the solver's last converged
    /// solution plus links adding at most `start_tolerance` of its cost: with the experience map's
    /// [`Params::map_solver`](crate::Params::map_solver), a deferred loop closure
    /// ([`Params::defer_tolerance`](crate::Params::defer_tolerance)).
    pub fn stopped_at_once(&self) -> bool {
        self.backend == Backend::HuberLm && self.iterations == 0 && self.termination == Termination::FunctionTolerance
    }
}

impl Termination {
    /// Whether the solve ended by a convergence tolerance (function, gradient or parameter).
    pub fn converged(self) -> bool {
        matches!(
            self,
            Termination::FunctionTolerance | Termination::GradientTolerance | Termination::ParameterTolerance
        )
    }
}

/// Optimises `graph` in place by sparse Levenberg–Marquardt, warm-started from its current poses.
///
/// A convenience over [`Solver::solve`] that builds the sparsity pattern from scratch.
pub fn solve(graph: &mut PoseGraph, params: &SolverParams) -> SolveReport {
    Solver::default().solve(graph, params)
}

/// The end of the last converged solve, to recognise a graph that only grew by links that cost (almost)
/// nothing, such as new experiences placed exactly by their odometry links.
#[derive(Debug)]
struct Converged {
    poses: Vec<Pose2>,
    edges: Vec<Edge>,
    fixed: usize,
    kernel: Kernel,
    cost: f64,
    /// The gradient at `poses`, in the variable layout of pattern number `pattern_id` extended by the
    /// poses appended to it ([`low_rank`](Solver::low_rank)); `None` when there is none.
    gradient: Option<(u64, Vec<f64>)>,
}

/// The last converged solve's graph is a prefix of the graph to solve: its cost, and the cost of the
/// edges appended since.
#[derive(Debug, Clone, Copy)]
struct Extension {
    cost: f64,
    added: f64,
}

/// A reusable solver: keeps the sparsity pattern and symbolic factorisation of the last graph shape, so
/// re-solving a graph whose edges did not change skips the symbolic analysis, and the end of the last
/// converged solve, so that a graph which only grew by links already satisfied (to within the function
/// tolerance) is not re-solved.
#[derive(Debug, Default)]
pub struct Solver {
    pattern: Option<Pattern>,
    amd: Option<AmdRecord>,
    converged: Option<Converged>,
    /// The numeric factorisation in `work.l_values`: of `H + D/μ` on `pattern` (`D` in `work.diag`),
    /// with this `μ`; `None` when there is none.
    factor: Option<f64>,
    /// Patterns built so far: the number of the current one.
    pattern_id: u64,
    work: Work,
}

/// The graph size and fill when AMD last ran.
#[derive(Debug, Clone, Copy)]
struct AmdRecord {
    n_vars: usize,
    fill: f64,
}

impl Solver {
    /// A solver with no cached pattern.
    pub fn new() -> Solver {
        Solver::default()
    }

    /// The pattern of `graph`. A graph that grows (the online map: poses appended, the fixed one the
    /// same) keeps the previous AMD ordering with the new poses eliminated last, which skips the
    /// ordering (about a third of the symbolic analysis); AMD runs afresh once the poses have grown by
    /// 10 % since the last AMD or the factor's fill (entries of `L` per entry of `H`) is 20 % above
    /// what AMD gave.
    fn grown_pattern(&mut self, graph: &PoseGraph) -> Option<Pattern> {
        let nv = graph.poses.len().saturating_sub(1);
        let fill = |p: &Pattern| p.symbolic.len_val() as f64 / p.structure.row_idx().len().max(1) as f64;
        let reuse = self
            .pattern
            .as_ref()
            .zip(self.amd.as_ref())
            .filter(|(p, a)| p.fixed == graph.fixed && p.n_poses <= graph.poses.len() && nv * 10 <= a.n_vars * 11);
        if let Some((old, amd)) = reuse {
            let fresh_fill = amd.fill;
            if let Some(p) = Pattern::build(graph, Some(&old.order)) {
                if fill(&p) <= 1.2 * fresh_fill {
                    return Some(p);
                }
            }
        }
        let p = Pattern::build(graph, None)?;
        self.amd = Some(AmdRecord { n_vars: p.order.len(), fill: fill(&p) });
        Some(p)
    }

    /// Whether `graph` is the last converged solution plus edges (and poses): then its cost and the cost
    /// the appended edges add. When that is within the function tolerance, re-solving could lower the
    /// cost by no more than what was added plus what the converged solve left, so the solve has
    /// converged at its start.
    fn extends_converged(&self, graph: &PoseGraph, kernel: Kernel) -> Option<Extension> {
        let c = self.converged.as_ref()?;
        let (np, ne) = (c.poses.len(), c.edges.len());
        let same = c.kernel == kernel
            && c.fixed == graph.fixed
            && graph.poses.len() >= np
            && graph.edges.len() >= ne
            && graph.poses[..np] == c.poses[..]
            && graph.edges[..ne] == c.edges[..];
        if !same {
            return None;
        }
        let closure = loop_closures(graph.poses.len(), &graph.edges);
        let added = kernel.cost(&graph.poses, &graph.edges[ne..], &closure[ne..]);
        Some(Extension { cost: c.cost + added, added })
    }

    /// Optimises `graph` in place by sparse Levenberg–Marquardt, warm-started from its current poses,
    /// holding `graph.fixed` fixed; θ stays wrapped into `(−π, π]`. The objective is Eq. (8) of Zeng et
    /// al. with `params.loss` on every edge and, when `params.dcs_phi > 0`, the DCS guard on the loop
    /// closures ([`PoseGraph::loop_closures`]); the report's costs are of that objective.
    ///
    /// Before any factorisation the solve stops ([`Termination::FunctionTolerance`], 0 iterations) when
    /// the graph is the previous converged solution of this solver plus edges that add at most
    /// `start_tolerance · cost` (the map's deferred loop closures, [`Params::defer_tolerance`](crate::Params::defer_tolerance)), and ([`Termination::GradientTolerance`]) when the gradient at the
    /// start is within `gradient_tolerance`.
    ///
    /// When the graph is the last factored graph plus up to 32 poses and links touching up to 16 of its
    /// poses, the steps reuse that factorisation with the new poses eliminated and the new links as a
    /// low-rank update (Woodbury identity; no symbolic analysis, `factorizations` 0); the first poorly
    /// predicted or slowly converging step falls back to factoring the grown pattern from the poses
    /// reached.
    ///
    /// The result depends on the input and `params` only: iteration limits and tolerances end the
    /// solve; `max_seconds` is a safety net reported as [`Termination::TimeBudget`].
    pub fn solve(&mut self, graph: &mut PoseGraph, params: &SolverParams) -> SolveReport {
        self.solve_observed(graph, params, &mut |_| {})
    }

    /// [`solve`](Self::solve), calling `observer` after every Levenberg–Marquardt iteration (for a
    /// progress line on large graphs; the low-rank warm steps are not reported).
    pub fn solve_observed(
        &mut self,
        graph: &mut PoseGraph,
        params: &SolverParams,
        observer: &mut dyn FnMut(&Progress),
    ) -> SolveReport {
        let start = Instant::now();
        let kernel = Kernel::new(params);
        let mut report = SolveReport::empty();
        if graph.validate().is_err() {
            report.termination = Termination::InvalidGraph;
            return report;
        }
        let extension = self.extends_converged(graph, kernel);
        if let Some(x) = extension.filter(|x| x.added <= params.start_tolerance * x.cost) {
            report.initial_cost = x.cost;
            report.final_cost = x.cost;
            report.termination = Termination::FunctionTolerance;
        } else {
            // the same objective as the last converged solve (its links possibly re-made, as after a
            // new yaw-rate bias): a fallback to Levenberg–Marquardt keeps its trust region
            let same_objective = self.converged.as_ref().is_some_and(|c| c.kernel == kernel && c.fixed == graph.fixed);
            let previous = self.converged.take().filter(|_| extension.is_some());
            let warm = previous.as_ref().zip(extension);
            let mut with_gradient = false;
            if graph.edges.is_empty() || graph.poses.len() < 2 {
                report.initial_cost = kernel.cost(&graph.poses, &graph.edges, &graph.loop_closures());
                report.final_cost = report.initial_cost;
            } else if self.low_rank(graph, params, kernel, start, &mut report, warm) {
                with_gradient = true;
            } else {
                self.levenberg_marquardt(graph, params, same_objective, kernel, start, &mut report, observer);
                with_gradient = self.pattern.as_ref().is_some_and(|p| p.matches(graph));
            }
            if report.termination.converged() {
                // the previous record (kept only when it is a prefix of the graph, `extension`) grows
                // into the new one: its edges are appended to, not copied again
                let (mut poses, mut edges) = previous.map(|c| (c.poses, c.edges)).unwrap_or_default();
                edges.extend_from_slice(&graph.edges[edges.len()..]);
                poses.clone_from(&graph.poses);
                self.converged = Some(Converged {
                    poses,
                    edges,
                    fixed: graph.fixed,
                    kernel,
                    cost: report.final_cost,
                    gradient: with_gradient.then(|| (self.pattern_id, self.work.g.clone())),
                });
            }
        }
        report.rejected_closures = rejected_closures(graph, params).iter().filter(|&&r| r).count();
        report.seconds = start.elapsed().as_secs_f64();
        report
    }

    /// Graduated non-convexity (Yang et al. 2020) over the DCS guard: solves with `Φ` from the largest
    /// loop-closure χ² at the start (every closure at full weight: least squares) down to
    /// `params.dcs_phi` by factors of [`GNC_FACTOR`], each stage warm-started from the last, with at most
    /// [`GNC_STAGE_ITERATIONS`] iterations and a function tolerance of `1e-3` except the last (DCS is
    /// Geman–McClure's weight, so this is GNC-GM with `μc² = Φ`). A wrong closure far from the odometry
    /// estimate is then judged against a map the correct closures have already bent, not against dead
    /// reckoning. The report sums the stages; its costs are of the final `Φ`. `dcs_phi ≤ 0`: a plain
    /// [`solve_observed`](Self::solve_observed).
    pub fn solve_graduated(
        &mut self,
        graph: &mut PoseGraph,
        params: &SolverParams,
        observer: &mut dyn FnMut(&Progress),
    ) -> SolveReport {
        if params.dcs_phi <= 0.0 || graph.validate().is_err() {
            return self.solve_observed(graph, params, observer);
        }
        let closure = graph.loop_closures();
        let largest = graph
            .edges
            .iter()
            .zip(&closure)
            .filter(|(_, &c)| c)
            .map(|(e, _)| e.squared_norm(&e.residual_at(&graph.poses)))
            .fold(0.0f64, f64::max);
        let initial_cost = Kernel::new(params).cost(&graph.poses, &graph.edges, &closure);
        let mut phi = largest.max(params.dcs_phi);
        let mut total = SolveReport::empty();
        loop {
            let last = phi <= params.dcs_phi;
            let stage = if last {
                *params
            } else {
                SolverParams {
                    dcs_phi: phi,
                    max_iterations: GNC_STAGE_ITERATIONS.min(params.max_iterations),
                    function_tolerance: params.function_tolerance.max(1e-3),
                    ..*params
                }
            };
            let r = self.solve_observed(graph, &stage, observer);
            total.iterations += r.iterations;
            total.factorizations += r.factorizations;
            total.accepted += r.accepted;
            total.seconds += r.seconds;
            total.symbolic_seconds += r.symbolic_seconds;
            total.factor_seconds += r.factor_seconds;
            if last || r.termination == Termination::InvalidGraph {
                total.final_cost = r.final_cost;
                total.termination = r.termination;
                total.rejected_closures = r.rejected_closures;
                break;
            }
            phi = (phi / GNC_FACTOR).max(params.dcs_phi);
        }
        total.initial_cost = initial_cost;
        total
    }

    /// Makes `self.pattern` the pattern of `graph` (kept when it matches); `false` when it cannot be
    /// built.
    fn ensure_pattern(&mut self, graph: &PoseGraph, report: &mut SolveReport) -> bool {
        if !self.pattern.as_ref().is_some_and(|p| p.matches(graph)) {
            let t = Instant::now();
            self.factor = None;
            self.pattern = self.grown_pattern(graph);
            self.pattern_id += 1;
            report.symbolic_seconds += t.elapsed().as_secs_f64();
        }
        self.pattern.is_some()
    }
}

/// Which edges of `graph` the robust kernel of `params` rejects at the current poses: loop closures
/// ([`PoseGraph::loop_closures`]) whose IRLS weight `ρ'` is below `1/4` of a plain least-squares
/// link's (for DCS: a Huber loss above `3Φ`). Odometry is never rejected. A rejected closure stays
/// in the graph and comes back when the estimate agrees with it again.
pub fn rejected_closures(graph: &PoseGraph, params: &SolverParams) -> Vec<bool> {
    let kernel = Kernel::new(params);
    let closure = graph.loop_closures();
    graph
        .edges
        .iter()
        .zip(&closure)
        .map(|(e, &lc)| {
            if !lc
                || e.from >= graph.poses.len()
                || e.to >= graph.poses.len()
                || e.offset.is_some_and(|o| o.vertex >= graph.poses.len())
            {
                return false;
            }
            let s = e.squared_norm(&e.residual_at(&graph.poses));
            kernel.eval(s, true).1 < REJECTED_WEIGHT
        })
        .collect()
}

/// Factor by which [`Solver::solve_graduated`] lowers `Φ` between stages.
pub const GNC_FACTOR: f64 = 2.0;
/// Most LM iterations of an intermediate [`Solver::solve_graduated`] stage.
pub const GNC_STAGE_ITERATIONS: usize = 10;

/// The IRLS weight below which a loop closure counts as rejected ([`rejected_closures`]).
const REJECTED_WEIGHT: f64 = 0.25;

#[cfg(test)]
mod tests {
    use super::linear::{gradient, mul, solve_dense, transpose};
    use super::*;
    use crate::graph::Edge;
    use crate::params::Loss;
    use cogmap_core::angle;

    const I3: [[f64; 3]; 3] = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];

    /// A closed square of side 1 walked anticlockwise: four odometry links and the closing link 3 → 0
    /// (exact), with the poses perturbed and the closing measurement off by (0.2, −0.1, 0.05).
    fn square(closure_error: Pose2) -> PoseGraph {
        use std::f64::consts::FRAC_PI_2;
        let step = Pose2::new(1.0, 0.0, FRAC_PI_2);
        let mut edges: Vec<Edge> =
            (0..3).map(|k| Edge { from: k, to: k + 1, delta: step, information: I3, offset: None }).collect();
        edges.push(Edge {
            from: 3,
            to: 0,
            delta: Pose2::new(1.0 + closure_error.x, closure_error.y, FRAC_PI_2 + closure_error.theta),
            information: I3,
            offset: None,
        });
        let poses = vec![
            Pose2::new(0.0, 0.0, 0.0),
            Pose2::new(1.3, 0.2, 1.4),
            Pose2::new(0.8, 1.4, 3.0),
            Pose2::new(-0.3, 0.9, -1.2),
        ];
        PoseGraph { poses, edges, ..Default::default() }
    }

    #[test]
    fn perturbed_square_converges_to_the_exact_square() {
        let mut g = square(Pose2::default());
        let params = SolverParams { loss: Loss::Trivial, ..Default::default() };
        let r = solve(&mut g, &params);
        use std::f64::consts::{FRAC_PI_2, PI};
        let want = [(0.0, 0.0, 0.0), (1.0, 0.0, FRAC_PI_2), (1.0, 1.0, PI), (0.0, 1.0, -FRAC_PI_2)];
        for (p, w) in g.poses.iter().zip(want) {
            assert!((p.x - w.0).abs() < 1e-6 && (p.y - w.1).abs() < 1e-6, "{p:?} vs {w:?}");
            assert!(angle::signed_delta(p.theta, w.2).abs() < 1e-4, "{p:?} vs {w:?}");
        }
        assert!(r.final_cost < 1e-12 && r.initial_cost > 0.5, "{r:?}");
        assert!(r.iterations < 20, "{r:?}");
    }

    #[test]
    fn inconsistent_closure_spreads_the_error() {
        let mut g = square(Pose2::new(0.2, -0.1, 0.05));
        let r = solve(&mut g, &SolverParams { loss: Loss::Trivial, ..Default::default() });
        // total error 0.2² + 0.1² + 0.05², spread over five... four equal links: cost ≈ ½·Σ/4 at best in xy
        assert!(r.final_cost > 0.0 && r.final_cost < 0.5 * (0.04 + 0.01 + 0.0025), "{r:?}");
        assert_eq!(g.poses[0], Pose2::new(0.0, 0.0, 0.0), "pose 0 is fixed");
    }

    #[test]
    fn pattern_is_reused_for_the_same_shape() {
        let mut s = Solver::new();
        let mut g = square(Pose2::default());
        s.solve(&mut g, &SolverParams::default());
        let before = s.pattern.as_ref().map(|p| p.structure.row_idx().len());
        g.poses[2].x += 0.5;
        let r = s.solve(&mut g, &SolverParams::default());
        assert_eq!(s.pattern.as_ref().map(|p| p.structure.row_idx().len()), before);
        assert!(r.final_cost < 1e-12, "{r:?}");
        // a new edge changes the pattern
        g.edges.push(Edge {
            from: 1,
            to: 3,
            delta: Pose2::new(1.0, 1.0, std::f64::consts::PI),
            information: I3,
            offset: None,
        });
        let r = s.solve(&mut g, &SolverParams::default());
        assert!(r.final_cost < 1e-10, "{r:?}");
    }

    #[test]
    fn a_graph_grown_by_satisfied_links_stops_at_once_and_a_new_closure_does_not() {
        let mut s = Solver::new();
        let mut g = square(Pose2::new(0.2, -0.1, 0.05));
        let params = SolverParams::default();
        let first = s.solve(&mut g, &params);
        assert!(first.iterations > 0 && first.factorizations > 0, "{first:?}");
        // a new pose placed exactly by its odometry link from pose 2
        let d = Pose2::new(0.5, 0.0, 0.0);
        let p2 = g.poses[2];
        let (sn, cs) = p2.theta.sin_cos();
        g.poses.push(Pose2::new(p2.x + cs * d.x - sn * d.y, p2.y + sn * d.x + cs * d.y, p2.theta));
        g.edges.push(Edge { from: 2, to: 4, delta: d, information: I3, offset: None });
        let before = g.poses.clone();
        let r = s.solve(&mut g, &params);
        assert_eq!((r.iterations, r.termination), (0, Termination::FunctionTolerance), "{r:?}");
        assert_eq!(g.poses, before);
        assert!((r.final_cost - first.final_cost).abs() < 1e-12);
        // a closure 4 → 0 that disagrees by 0.3 m is solved
        g.edges.push(Edge { from: 4, to: 0, delta: Pose2::new(0.3, 0.0, 0.0), information: I3, offset: None });
        let r = s.solve(&mut g, &params);
        assert!(r.iterations > 0 && r.final_cost < r.initial_cost, "{r:?}");
        // and gives what a fresh solver gives
        let mut fresh = g.clone();
        fresh.poses = before;
        let rf = solve(&mut fresh, &params);
        assert!((rf.final_cost - r.final_cost).abs() < 1e-6 * r.final_cost.max(1e-9), "{rf:?} vs {r:?}");
    }

    #[test]
    fn a_kept_ordering_solves_a_growing_chain_like_a_fresh_one() {
        // a chain of 200 poses with a closure every 20, grown 5 poses (≤ 10 %, so the AMD ordering is
        // kept) at a time with one solver from 100
        let n = 200;
        let step = Pose2::new(0.1, 0.0, 0.05);
        let mut full = PoseGraph::default();
        let mut p = Pose2::default();
        for k in 0..n {
            full.poses.push(p);
            let (sn, cs) = p.theta.sin_cos();
            p = Pose2::new(
                p.x + cs * step.x - sn * step.y,
                p.y + sn * step.x + cs * step.y,
                angle::wrap_pi(p.theta + step.theta),
            );
            if k + 1 < n {
                full.edges.push(Edge { from: k, to: k + 1, delta: step, information: I3, offset: None });
            }
            if k >= 20 && k % 20 == 0 {
                full.edges.push(Edge {
                    from: k,
                    to: k - 20,
                    delta: Pose2::new(0.05, 0.02, 0.01),
                    information: I3,
                    offset: None,
                });
            }
        }
        let mut s = Solver::new();
        let params = SolverParams::default();
        let mut grown = PoseGraph::default();
        for m in (100..=n).step_by(5) {
            grown.poses.extend_from_slice(&full.poses[grown.poses.len()..m]);
            grown.edges = full.edges.iter().filter(|e| e.from < m && e.to < m).copied().collect();
            let r = s.solve(&mut grown, &params);
            let mut fresh = grown.clone();
            let rf = solve(&mut fresh, &params);
            assert!((r.final_cost - rf.final_cost).abs() <= 1e-4 * rf.final_cost, "{m}: {r:?} vs {rf:?}");
        }
    }

    #[test]
    fn an_invalid_graph_is_reported_not_solved() {
        let mut g = square(Pose2::default());
        g.edges[1].to = 9;
        let before = g.clone();
        let r = solve(&mut g, &SolverParams::default());
        assert_eq!(r.termination, Termination::InvalidGraph);
        assert_eq!(g, before);
    }

    #[test]
    fn dense_solve_matches_a_known_solution() {
        // column-major [[0, 2, 1], [1, 1, 0], [3, 0, 1]] (a zero first pivot), x = (1, −2, 3)
        let mut a = vec![0.0, 1.0, 3.0, 2.0, 1.0, 0.0, 1.0, 0.0, 1.0];
        let mut b = vec![-1.0, -1.0, 6.0];
        assert!(solve_dense(&mut a, &mut b, 3));
        for (x, want) in b.iter().zip([1.0, -2.0, 3.0]) {
            assert!((x - want).abs() < 1e-12, "{b:?}");
        }
        let mut singular = vec![1.0, 2.0, 2.0, 4.0];
        assert!(!solve_dense(&mut singular, &mut [1.0, 1.0], 2));
    }

    /// A chain of 40 poses with closures every 10, perturbed, solved by one solver; then one more closure.
    fn chain_and_new_closure() -> (PoseGraph, Edge) {
        let step = Pose2::new(0.2, 0.0, 0.15);
        let mut g = PoseGraph::default();
        let mut p = Pose2::default();
        for k in 0..40usize {
            let noise = 0.01 * ((k * 7 % 5) as f64 - 2.0);
            g.poses.push(Pose2::new(p.x + noise, p.y - noise, angle::wrap_pi(p.theta + noise)));
            let (sn, cs) = p.theta.sin_cos();
            p = Pose2::new(
                p.x + cs * step.x - sn * step.y,
                p.y + sn * step.x + cs * step.y,
                angle::wrap_pi(p.theta + step.theta),
            );
            if k + 1 < 40 {
                g.edges.push(Edge {
                    from: k,
                    to: k + 1,
                    delta: step,
                    information: [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 10.0]],
                    offset: None,
                });
            }
            if k >= 10 && k % 10 == 0 {
                g.edges.push(Edge {
                    from: k,
                    to: k - 10,
                    delta: Pose2::new(0.03, -0.02, 0.01),
                    information: I3,
                    offset: None,
                });
            }
        }
        let closure = Edge { from: 35, to: 22, delta: Pose2::new(0.05, 0.04, -0.02), information: I3, offset: None };
        (g, closure)
    }

    /// The step `δ = −M⁻¹g` (per pose, 3 entries; 0 for the fixed pose) of the matrix a low-rank solve of
    /// `g` on `s`'s kept factorisation stands for, densely: the kept `A = H + D/μ` on the old variables,
    /// the appended links' `J_cᵀ W J_c` over old and new, and `D_y/μ` on the new diagonal.
    fn dense_low_rank_step(s: &Solver, g: &PoseGraph, params: &SolverParams) -> Vec<[f64; 3]> {
        let pat = s.pattern.as_ref().expect("pattern");
        let radius = s.factor.expect("a kept factorisation");
        let n_old = pat.col_ptr.len() - 1;
        let mut var = pat.var.clone();
        var.extend(n_old / 3..n_old / 3 + g.poses.len() - pat.n_poses);
        let n = n_old + 3 * (g.poses.len() - pat.n_poses);
        let mut dense = vec![0.0; n * n];
        for c in 0..n_old {
            for k in pat.col_ptr[c]..pat.col_ptr[c + 1] {
                let r = pat.structure.row_idx()[k];
                dense[c * n + r] = s.work.a[k];
                dense[r * n + c] = s.work.a[k];
            }
        }
        let closures = loop_closures(g.poses.len(), &g.edges);
        let kernel = Kernel::new(params);
        let mut grad = vec![0.0; n];
        gradient(&var, &g.poses, &g.edges, &closures, kernel, &mut grad);
        let mut new_diag = vec![0.0; n];
        for (e, &lc) in g.edges[pat.endpoints.len()..].iter().zip(&closures[pat.endpoints.len()..]) {
            let (f, (ji, jj)) = e.linearize(&g.poses[e.from], &g.poses[e.to]);
            let (_, wt) = kernel.eval(e.squared_norm(&f), lc);
            let c = e.information.map(|row| row.map(|v| v * wt));
            let blocks = [(var[e.from], ji), (var[e.to], jj)];
            for &(va, ja) in blocks.iter().filter(|b| b.0 != usize::MAX) {
                for &(vb, jb) in blocks.iter().filter(|b| b.0 != usize::MAX) {
                    let h = mul(&mul(&transpose(&ja), &c), &jb);
                    for a in 0..3 {
                        for b in 0..3 {
                            dense[(3 * vb + b) * n + 3 * va + a] += h[a][b];
                            if 3 * va + a >= n_old && va == vb && a == b {
                                new_diag[3 * va + a] += h[a][b];
                            }
                        }
                    }
                }
            }
        }
        for (k, d) in new_diag.iter().enumerate().skip(n_old) {
            dense[k * n + k] += d.clamp(1e-6, 1e32) / radius;
        }
        let mut want: Vec<f64> = grad.iter().map(|v| -v).collect();
        assert!(solve_dense(&mut dense, &mut want, n));
        var.iter().map(|&v| if v == usize::MAX { [0.0; 3] } else { [0, 1, 2].map(|a| want[3 * v + a]) }).collect()
    }

    /// One low-rank iteration on `g` with `s` moves every pose by `want`.
    fn assert_one_low_rank_step(s: &mut Solver, g: &mut PoseGraph, params: &SolverParams, want: &[[f64; 3]]) {
        let before = g.poses.clone();
        let r = s.solve(g, &SolverParams { max_iterations: 1, ..*params });
        assert_eq!((r.iterations, r.accepted, r.factorizations), (1, 1, 0), "{r:?}");
        let mut largest = 0.0f64;
        for (k, ((p, q), w)) in g.poses.iter().zip(&before).zip(want).enumerate() {
            let got = [p.x - q.x, p.y - q.y, angle::signed_delta(q.theta, p.theta)];
            for a in 0..3 {
                assert!((got[a] - w[a]).abs() < 1e-9, "pose {k}: {got:?} vs {w:?}");
                largest = largest.max(w[a].abs());
            }
        }
        assert!(largest > 1e-3, "the step moves the poses: {largest}");
    }

    #[test]
    fn the_low_rank_step_equals_the_step_of_the_updated_matrix() {
        let (mut g, closure) = chain_and_new_closure();
        let mut s = Solver::new();
        let params = SolverParams::default();
        s.solve(&mut g, &params);
        assert!(s.factor.is_some(), "a factorisation is kept");
        g.edges.push(closure);
        let want = dense_low_rank_step(&s, &g, &params);
        assert_one_low_rank_step(&mut s, &mut g, &params, &want);
    }

    /// [`chain_and_new_closure`] solved by a new solver, then three new poses along odometry from pose 39
    /// (placed 1 cm off) and a closure 42 → 20.
    fn chain_grown_by_poses() -> (Solver, PoseGraph) {
        let (mut g, _) = chain_and_new_closure();
        let mut s = Solver::new();
        s.solve(&mut g, &SolverParams::default());
        let step = Pose2::new(0.2, 0.0, 0.15);
        let information = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 10.0]];
        for k in 39..42 {
            let p = g.poses[k];
            let (sn, cs) = p.theta.sin_cos();
            g.poses.push(Pose2::new(p.x + cs * 0.2 + 0.01, p.y + sn * 0.2, angle::wrap_pi(p.theta + 0.15)));
            g.edges.push(Edge { from: k, to: k + 1, delta: step, information, offset: None });
        }
        g.edges.push(Edge { from: 42, to: 20, delta: Pose2::new(0.05, -0.03, 0.02), information: I3, offset: None });
        (s, g)
    }

    #[test]
    fn appended_poses_are_eliminated_exactly_in_the_low_rank_step() {
        let params = SolverParams::default();
        let (mut s, mut g) = chain_grown_by_poses();
        let want = dense_low_rank_step(&s, &g, &params);
        assert_one_low_rank_step(&mut s, &mut g, &params, &want);
        // and the whole solve, without factoring, reaches a fresh solver's cost
        let (mut s, mut g) = chain_grown_by_poses();
        let mut cold = g.clone();
        let r = s.solve(&mut g, &params);
        let rc = solve(&mut cold, &params);
        assert!(r.termination.converged() && r.factorizations == 0 && r.iterations > 0, "{r:?}");
        assert!((r.final_cost - rc.final_cost).abs() <= 1e-4 * rc.final_cost, "{r:?} vs {rc:?}");
    }

    #[test]
    fn a_warm_solve_after_a_new_closure_reaches_the_cold_cost_without_factoring() {
        let (mut g, closure) = chain_and_new_closure();
        let mut s = Solver::new();
        let params = SolverParams::default();
        s.solve(&mut g, &params);
        g.edges.push(closure);
        let mut cold = g.clone();
        let r = s.solve(&mut g, &params);
        assert_eq!(r.factorizations, 0, "{r:?}");
        assert_eq!(r.termination, Termination::FunctionTolerance, "{r:?}");
        assert!(r.final_cost < r.initial_cost, "{r:?}");
        let rc = solve(&mut cold, &params);
        assert!((r.final_cost - rc.final_cost).abs() <= 1e-4 * rc.final_cost, "{r:?} vs {rc:?}");
        let rmse = aligned_rmse_of(&g.poses, &cold.poses);
        assert!(rmse < 1e-3, "warm and cold optima differ by {rmse}");
        // a second new closure adds to the same kept factorisation
        let second = Edge { from: 38, to: 12, delta: Pose2::new(0.0, 0.02, 0.0), information: I3, offset: None };
        g.edges.push(second);
        cold.edges.push(second);
        let r2 = s.solve(&mut g, &params);
        let rc2 = solve(&mut cold, &params);
        assert!((r2.final_cost - rc2.final_cost).abs() <= 1e-4 * rc2.final_cost, "{r2:?} vs {rc2:?}");
    }

    #[test]
    fn closures_adding_less_than_the_start_tolerance_wait_until_together_they_add_more() {
        let (mut g, _) = chain_and_new_closure();
        let params = SolverParams { loss: Loss::Trivial, dcs_phi: 0.0, ..Default::default() };
        let mut s = Solver::new();
        let c0 = s.solve(&mut g, &params).final_cost;
        // closures the solution satisfies but for 1 mm along: each adds ½·0.001² (Ω = I)
        let near = |g: &PoseGraph, from: usize, to: usize| {
            let mut delta = g.poses[from].between(&g.poses[to]);
            delta.x += 0.001;
            Edge { from, to, delta, information: I3, offset: None }
        };
        let added = 0.5 * 0.001f64.powi(2);
        assert!(added < 1e-3 * c0, "the chain's cost {c0} dwarfs a closure's");
        let tolerant = SolverParams { start_tolerance: 1.5 * added / c0, ..params };
        let first = near(&g, 35, 12);
        g.edges.push(first);
        let before = g.poses.clone();
        let r = s.solve(&mut g, &tolerant);
        assert_eq!((r.iterations, r.termination), (0, Termination::FunctionTolerance), "{r:?}");
        assert_eq!(g.poses, before, "deferred: nothing moves");
        assert!((r.final_cost - (c0 + added)).abs() <= 1e-9 * c0, "{r:?} vs {c0} + {added}");
        // with the plain solver's start tolerance the same closure is solved for
        let mut plain = g.clone();
        let rp = Solver::new().solve(&mut plain, &params);
        assert!(rp.iterations > 0 && rp.final_cost < r.final_cost, "{rp:?}");
        // a second such closure: together they add more than the tolerance, and both are solved for
        g.edges.push(near(&g, 38, 5));
        let mut cold = g.clone();
        let r2 = s.solve(&mut g, &tolerant);
        assert!(r2.iterations > 0 && r2.termination.converged(), "{r2:?}");
        assert!((r2.initial_cost - (c0 + 2.0 * added)).abs() <= 1e-9 * c0, "{r2:?}");
        let rc = solve(&mut cold, &params);
        assert!((r2.final_cost - rc.final_cost).abs() <= 1e-4 * rc.final_cost, "{r2:?} vs {rc:?}");
    }

    fn aligned_rmse_of(a: &[Pose2], b: &[Pose2]) -> f64 {
        let s: f64 = a.iter().zip(b).map(|(p, q)| (p.x - q.x).powi(2) + (p.y - q.y).powi(2)).sum();
        (s / a.len().max(1) as f64).sqrt()
    }
}
