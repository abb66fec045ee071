//! Levenberg–Marquardt with Ceres' trust-region strategy, and chord steps on a kept factorisation.
use super::linear::Kernel;
use super::low_rank::SLOW_CHORD;
use super::step::max_abs;
use super::{SolveReport, Solver, Termination};
use crate::graph::PoseGraph;
use crate::params::SolverParams;
use std::time::Instant;

impl Solver {
    /// Ceres' `LevenbergMarquardtStrategy` from the current poses: linearise, factor `H + D/μ`, step,
    /// accept on a gain ratio above `1e-3` (then `μ ← μ / max(1/3, 1 − (2ρ − 1)³)`, `ν ← 2`) or shrink
    /// (`μ ← μ/ν`, `ν ← 2ν`), until a tolerance or `max_iterations`. `μ` starts at
    /// `initial_trust_region_radius`, or (`warm`: the objective is the last converged solve's, on a
    /// graph that grew from it or whose measurements were re-made) at the radius of the kept
    /// factorisation when that is larger: the trust the last solve earned.
    #[allow(clippy::too_many_arguments)]
    pub(super) fn levenberg_marquardt(
        &mut self,
        graph: &mut PoseGraph,
        params: &SolverParams,
        warm: bool,
        kernel: Kernel,
        start: Instant,
        report: &mut SolveReport,
        observer: &mut dyn FnMut(&Progress),
    ) {
        // a warm solve goes on with the trust region the kept factorisation was damped with
        let initial = params.initial_trust_region_radius;
        let radius = self.factor.filter(|_| warm).map_or(initial, |r| r.max(initial));
        let Some(mut cost) = self.start_levenberg_marquardt(graph, kernel, report) else { return };
        let Some(pat) = self.pattern.as_mut() else { return };
        let w = &mut self.work;
        let mut region = TrustRegion::new(radius);
        // `stale`: `h`, `diag` and the factorisation are of earlier poses, `g` of the current ones (a
        // chord step comes next)
        let mut stale = false;
        // the cost decrease of the last accepted step, against which a chord step's is judged
        let mut previous_decrease = f64::INFINITY;
        loop {
            if let Some(end) = stop_before(w.g.as_slice(), params, report, start) {
                report.termination = end;
                break;
            }
            if report.iterations >= params.max_iterations {
                break;
            }
            report.iterations += 1;
            let chord = stale && self.factor.is_some();
            if !w.solve_step(pat, chord, region.radius, report) {
                self.factor = None;
                if chord {
                    (cost, stale) = (w.relinearize(pat, graph, kernel, false), false);
                } else if region.reject() {
                    report.termination = Termination::TrustRegionCollapsed;
                    break;
                }
                continue;
            }
            let radius = if chord { self.factor.unwrap_or(region.radius) } else { region.radius };
            self.factor = Some(radius);
            if !chord && w.step_is_small(&graph.poses, params.parameter_tolerance) {
                report.termination = Termination::ParameterTolerance;
                break;
            }
            let (new_cost, gain) = w.evaluate_candidate(pat, graph, kernel, cost, radius);
            let converged = (cost - new_cost).abs() <= params.function_tolerance * cost;
            // a chord step must be predicted well to be kept
            let accept = new_cost.is_finite() && gain > if chord { 0.25 } else { 1e-3 };
            observer(&Progress {
                iteration: report.iterations,
                cost: if accept { new_cost } else { cost },
                candidate_cost: new_cost,
                gradient_max_norm: max_abs(&w.g),
                radius,
                accepted: accept,
                seconds: start.elapsed().as_secs_f64(),
            });
            if accept {
                // a chord step that converges slowly ([`SLOW_CHORD`]) is followed by a
                // fresh factorisation
                let decrease = cost - new_cost;
                let slow = chord && decrease > SLOW_CHORD * previous_decrease;
                previous_decrease = decrease;
                std::mem::swap(&mut graph.poses, &mut w.candidate);
                stale = params.chord_steps && !slow;
                cost = w.relinearize(pat, graph, kernel, stale);
                report.accepted += 1;
                report.final_cost = cost;
                if !chord {
                    region.accept(gain);
                }
                if converged {
                    report.termination = Termination::FunctionTolerance;
                    break;
                }
            } else if chord {
                // the stale factorisation no longer models the cost: linearise afresh here
                (cost, stale) = (w.relinearize(pat, graph, kernel, false), false);
            } else if region.reject() {
                report.termination = Termination::TrustRegionCollapsed;
                break;
            }
        }
    }
}

impl Solver {
    /// The pattern of `graph` made current, the buffers sized and the first linearisation; returns the
    /// cost (`None`, with the report's costs set, when there is no pattern).
    fn start_levenberg_marquardt(
        &mut self,
        graph: &PoseGraph,
        kernel: Kernel,
        report: &mut SolveReport,
    ) -> Option<f64> {
        if !self.ensure_pattern(graph, report) {
            report.initial_cost = kernel.cost(&graph.poses, &graph.edges, &graph.loop_closures());
            report.final_cost = report.initial_cost;
            return None;
        }
        let pat = self.pattern.as_mut()?;
        self.work.resize(pat, &graph.poses);
        let cost = self.work.relinearize(pat, graph, kernel, false);
        if report.initial_cost.is_nan() {
            report.initial_cost = cost;
        }
        report.final_cost = cost;
        report.termination = Termination::MaxIterations;
        self.factor = None;
        Some(cost)
    }
}

/// The tolerance or budget that ends the solve before its next iteration: the gradient tolerance
/// (`max |g|`), or the `max_seconds` safety net.
fn stop_before(g: &[f64], params: &SolverParams, report: &SolveReport, start: Instant) -> Option<Termination> {
    if max_abs(g) <= params.gradient_tolerance {
        Some(Termination::GradientTolerance)
    } else if report.iterations < params.max_iterations && start.elapsed().as_secs_f64() > params.max_seconds {
        Some(Termination::TimeBudget)
    } else {
        None
    }
}

/// One Levenberg–Marquardt iteration, as [`Solver::solve_observed`] reports it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Progress {
    /// 1-based iteration number.
    pub iteration: usize,
    /// Cost after the iteration (the candidate's when accepted).
    pub cost: f64,
    /// Cost of the step's candidate.
    pub candidate_cost: f64,
    /// `max |g|` at the start of the iteration.
    pub gradient_max_norm: f64,
    /// Trust-region radius `μ` the step was solved with.
    pub radius: f64,
    /// Whether the step was accepted.
    pub accepted: bool,
    /// Seconds since the solve started.
    pub seconds: f64,
}

/// The LM trust region of Ceres' `LevenbergMarquardtStrategy`: radius `μ` and shrink factor `ν`.
#[derive(Debug, Clone, Copy)]
pub(super) struct TrustRegion {
    pub(super) radius: f64,
    pub(super) decrease: f64,
}

impl TrustRegion {
    pub(super) fn new(radius: f64) -> TrustRegion {
        TrustRegion { radius, decrease: 2.0 }
    }

    /// After a step with gain ratio `gain`: `μ ← μ / max(1/3, 1 − (2ρ − 1)³)` (at most `1e16`).
    pub(super) fn accept(&mut self, gain: f64) {
        self.radius = (self.radius / (1.0f64 / 3.0).max(1.0 - (2.0 * gain - 1.0).powi(3))).min(1e16);
        self.decrease = 2.0;
    }

    /// After a rejected step: `μ ← μ/ν`, `ν ← 2ν`; `true` when `μ` fell below `1e-32`.
    pub(super) fn reject(&mut self) -> bool {
        self.radius /= self.decrease;
        self.decrease *= 2.0;
        self.radius < 1e-32
    }
}
