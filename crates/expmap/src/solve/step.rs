//! One step of the linear system: damped, chord, and the candidate it gives.
use super::linear::{gradient, linearize, Kernel};
use super::pattern::Pattern;
use super::SolveReport;
use crate::graph::{wrap_pi_lazily, PoseGraph};
use cogmap_core::Pose2;
use faer::dyn_stack::MemStack;
use faer::linalg::cholesky::llt::factor::LltRegularization;
use faer::sparse::linalg::cholesky::LltRef;
use faer::sparse::SparseColMatRef;
use faer::{Conj, MatMut, Par, Side};
use std::time::Instant;

/// Buffers reused between solves.
#[derive(Debug, Default)]
pub(super) struct Work {
    pub(super) h: Vec<f64>,
    pub(super) a: Vec<f64>,
    pub(super) g: Vec<f64>,
    pub(super) g_new: Vec<f64>,
    pub(super) delta: Vec<f64>,
    pub(super) diag: Vec<f64>,
    pub(super) l_values: Vec<f64>,
    pub(super) candidate: Vec<Pose2>,
    /// Low-rank steps ([`Solver::low_rank`](super::Solver)): `Z = A⁻¹P` of the kept factorisation `A`
    /// for the variable blocks in `zc_blocks` (column-major, `n × 3·zc_blocks.len()`), cleared with every
    /// new factorisation.
    pub(super) zc: Vec<f64>,
    pub(super) zc_blocks: Vec<usize>,
    /// The scaling `D` of a low-rank step: `diag` and that of the appended poses.
    pub(super) diag_ext: Vec<f64>,
}

pub(super) fn max_abs(v: &[f64]) -> f64 {
    v.iter().fold(0.0f64, |m, x| m.max(x.abs()))
}

impl Work {
    /// Sizes the buffers for `pat`; the candidate starts as `poses`.
    pub(super) fn resize(&mut self, pat: &Pattern, poses: &[Pose2]) {
        let n = pat.col_ptr.len() - 1;
        let nnz = pat.structure.row_idx().len();
        self.h.resize(nnz, 0.0);
        self.a.resize(nnz, 0.0);
        self.g.resize(n, 0.0);
        self.g_new.resize(n, 0.0);
        self.delta.resize(n, 0.0);
        self.diag.resize(n, 0.0);
        self.l_values.resize(pat.symbolic.len_val(), 0.0);
        self.candidate.clear();
        self.candidate.extend_from_slice(poses);
    }

    /// Factors `A = H + D/μ` into `l_values` and solves `A δ = −g`; `false` when `A` is not positive
    /// definite or the step is not finite.
    pub(super) fn damped_step(&mut self, pat: &mut Pattern, radius: f64) -> bool {
        let n = self.delta.len();
        self.zc.clear();
        self.zc_blocks.clear();
        self.a.copy_from_slice(&self.h);
        for k in 0..n {
            self.a[pat.col_ptr[k + 1] - 1] += self.diag[k] / radius;
        }
        let llt = pat.symbolic.factorize_numeric_llt(
            &mut self.l_values,
            SparseColMatRef::new(pat.structure.as_ref(), &self.a),
            Side::Upper,
            LltRegularization::default(),
            Par::Seq,
            MemStack::new(&mut pat.mem),
            Default::default(),
        );
        let Ok(llt) = llt else { return false };
        for (d, gk) in self.delta.iter_mut().zip(&self.g) {
            *d = -gk;
        }
        let rhs = MatMut::from_column_major_slice_mut(&mut self.delta, n, 1);
        llt.solve_in_place_with_conj(Conj::No, rhs, Par::Seq, MemStack::new(&mut pat.mem));
        self.delta.iter().all(|v| v.is_finite())
    }

    /// A chord step: solves `A δ = −g` with the kept factorisation `A` in `l_values` (of earlier poses)
    /// and the current gradient.
    pub(super) fn kept_step(&mut self, pat: &mut Pattern) -> bool {
        let n = self.delta.len();
        if self.l_values.len() != pat.symbolic.len_val() {
            return false;
        }
        let llt = LltRef::new(&pat.symbolic, &self.l_values);
        for (d, gk) in self.delta.iter_mut().zip(&self.g) {
            *d = -gk;
        }
        let rhs = MatMut::from_column_major_slice_mut(&mut self.delta, n, 1);
        llt.solve_in_place_with_conj(Conj::No, rhs, Par::Seq, MemStack::new(&mut pat.mem));
        self.delta.iter().all(|v| v.is_finite())
    }

    /// One linear solve of an LM iteration, timed into `report.factor_seconds`: a chord step on the kept
    /// factorisation, or (counted in `report.factorizations`) a fresh one of `H + D/μ`.
    pub(super) fn solve_step(&mut self, pat: &mut Pattern, chord: bool, radius: f64, report: &mut SolveReport) -> bool {
        let t_factor = Instant::now();
        let solved = if chord {
            self.kept_step(pat)
        } else {
            report.factorizations += 1;
            self.damped_step(pat, radius)
        };
        report.factor_seconds += t_factor.elapsed().as_secs_f64();
        solved
    }

    /// The cost at `graph.poses`, with the gradient only (`gradient_only`: a chord step comes next) or
    /// with `H`, `g` and `D` ([`linearize`]).
    pub(super) fn relinearize(&mut self, pat: &Pattern, graph: &PoseGraph, kernel: Kernel, gradient_only: bool) -> f64 {
        if gradient_only {
            gradient(&pat.var, &graph.poses, &graph.edges, &pat.closure, kernel, &mut self.g)
        } else {
            linearize(pat, graph, kernel, &mut self.h, &mut self.g, &mut self.diag)
        }
    }

    /// Ceres' `parameter_tolerance` test: `‖δ‖ ≤ tol·(‖x‖ + tol)`.
    pub(super) fn step_is_small(&self, poses: &[Pose2], tolerance: f64) -> bool {
        let step = self.delta.iter().map(|v| v * v).sum::<f64>().sqrt();
        let x = poses.iter().map(|p| p.x * p.x + p.y * p.y + p.theta * p.theta).sum::<f64>().sqrt();
        step <= tolerance * (x + tolerance)
    }

    /// Puts `poses ⊕ δ` into `candidate`; returns its cost and the gain ratio against the model
    /// decrease `−gᵀδ − ½δᵀHδ = ½(−gᵀδ + δᵀDδ/μ)` (since `(H + D/μ)δ = −g`).
    pub(super) fn evaluate_candidate(
        &mut self,
        pat: &Pattern,
        graph: &PoseGraph,
        kernel: Kernel,
        cost: f64,
        radius: f64,
    ) -> (f64, f64) {
        apply_step(&pat.var, &graph.poses, &self.delta, &mut self.candidate);
        let new_cost = kernel.cost(&self.candidate, &graph.edges, &pat.closure);
        (new_cost, gain_ratio(&self.g, &self.delta, &self.diag, radius, cost - new_cost))
    }

    /// Sizes the low-rank buffers for `n` variables (the kept factorisation's and the appended poses');
    /// the candidate starts as `poses`.
    pub(super) fn resize_low_rank(&mut self, n: usize, poses: &[Pose2]) {
        self.g.resize(n, 0.0);
        self.g_new.resize(n, 0.0);
        self.delta.resize(n, 0.0);
        self.candidate.clear();
        self.candidate.extend_from_slice(poses);
    }
}

/// The gain ratio of a step `δ` that lowered the cost by `actual`: against the model decrease
/// `−gᵀδ − ½δᵀHδ = ½(−gᵀδ + δᵀDδ/μ)` (since `(H + D/μ)δ = −g`); `−1` when the model predicts no
/// decrease.
pub(super) fn gain_ratio(g: &[f64], delta: &[f64], diag: &[f64], radius: f64, actual: f64) -> f64 {
    let g_delta: f64 = g.iter().zip(delta).map(|(a, b)| a * b).sum();
    let d_delta: f64 = diag.iter().zip(delta).map(|(d, x)| d * x * x).sum();
    let model = 0.5 * (-g_delta + d_delta / radius);
    if model > 0.0 {
        actual / model
    } else {
        -1.0
    }
}

/// `candidate = poses ⊕ δ` (the fixed pose unchanged, θ wrapped); `var` as in [`gradient`].
pub(super) fn apply_step(var: &[usize], poses: &[Pose2], delta: &[f64], candidate: &mut [Pose2]) {
    for (k, p) in poses.iter().enumerate() {
        let v = var[k];
        candidate[k] = if v == usize::MAX {
            *p
        } else {
            Pose2::new(p.x + delta[3 * v], p.y + delta[3 * v + 1], wrap_pi_lazily(p.theta + delta[3 * v + 2]))
        };
    }
}
