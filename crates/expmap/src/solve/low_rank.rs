//! A new loop closure solved on the kept factorisation: the Woodbury low-rank update.
use super::linear::{gradient, mat_vec, solve_dense, Kernel, M3};
use super::pattern::Pattern;
use super::step::{apply_step, gain_ratio, max_abs};
use super::{SolveReport, Solver, Termination};
use crate::graph::{loop_closures, PoseGraph};
use crate::params::SolverParams;
use faer::dyn_stack::{MemBuffer, MemStack};
use faer::sparse::linalg::cholesky::LltRef;
use faer::{Conj, MatMut, Par};
use std::time::Instant;

/// At most this many links appended since the last factorisation are solved by the low-rank update
/// ([`Solver::low_rank`]); more, and the grown pattern is factored afresh.
pub(super) const MAX_LOW_RANK_LINKS: usize = 8;

impl Solver {
    /// Solves a graph that is the last factored pattern's graph plus `k ≤ 8` new links between existing
    /// poses (a new loop closure) without a new symbolic analysis or numeric factorisation. Each new
    /// link adds `J_cᵀ W J_c` (`W = ρ'·Ω`, `J_c` = `[∂f/∂e_i, I]` on its two pose blocks) to the normal
    /// equations, a rank-3 term `U C Uᵀ` with `U = J_cᵀ`, `C = W`; stacked, rank `3k`. With `A` the kept
    /// factorisation of `H + D/μ`, the step of `(A + U C Uᵀ) δ = −g` is, by the Woodbury identity in the
    /// form that needs no `C⁻¹` (a DCS weight may vanish),
    ///
    /// ```text
    /// y = A⁻¹(−g),  Z = A⁻¹U,  (I + C·UᵀZ) t = C·Uᵀy,  δ = y − Z t
    /// ```
    ///
    /// (`I + C·UᵀZ` is similar to `I + C^½ UᵀA⁻¹U C^½`, so it is regular): `3k` triangular solves once,
    /// then one and a `3k × 3k` system per iteration. `C` is taken at the current poses every iteration,
    /// `U` (and `Z`) at the first, `A` stays: these are chord steps of the approximate Hessian
    /// `A + U C Uᵀ`, kept when their gain ratio exceeds 0.25, and the solve ends by the function (or
    /// gradient) tolerance on a kept step, as a chord step ends it.
    ///
    /// Returns `true` when the solve converged here (`report` filled in, the kept factorisation and
    /// pattern left for the next solve, which may add more links up to 8 in all); `false` when it does
    /// not apply or a step was poor, with `graph.poses` at the last accepted step: the caller then
    /// factors the grown pattern afresh.
    pub(super) fn low_rank(
        &mut self,
        graph: &mut PoseGraph,
        params: &SolverParams,
        kernel: Kernel,
        start: Instant,
        report: &mut SolveReport,
    ) -> bool {
        let (Some(pat), Some(radius)) = (self.pattern.as_mut(), self.factor) else {
            return false;
        };
        let ne = pat.endpoints.len();
        let n = pat.col_ptr.len() - 1;
        let w = &mut self.work;
        if !low_rank_applies(pat, graph) || w.l_values.len() != pat.symbolic.len_val() || w.diag.len() != n {
            return false;
        }
        let m = 3 * (graph.edges.len() - ne);
        let Ok(mut mem) = MemBuffer::try_new(pat.symbolic.solve_in_place_scratch::<f64>(m, Par::Seq)) else {
            return false;
        };
        let closure = loop_closures(graph.poses.len(), &graph.edges);
        w.resize_low_rank(n, m, &graph.poses);
        let llt = LltRef::new(&pat.symbolic, &w.l_values);
        let solve = |x: &mut [f64], columns: usize, mem: &mut MemBuffer| {
            let x = MatMut::from_column_major_slice_mut(x, n, columns);
            llt.solve_in_place_with_conj(Conj::No, x, Par::Seq, MemStack::new(mem));
        };
        let mut cost = gradient(pat, &graph.poses, &graph.edges, &closure, kernel, &mut w.g);
        report.initial_cost = cost;
        report.final_cost = cost;
        if max_abs(&w.g) <= params.gradient_tolerance {
            report.termination = Termination::GradientTolerance;
            return true;
        }
        let mut update = LowRank { n, m, blocks: Vec::with_capacity(m / 3), have_z: false };
        while report.iterations < params.max_iterations {
            if start.elapsed().as_secs_f64() > params.max_seconds {
                return false;
            }
            report.iterations += 1;
            let t_factor = Instant::now();
            update.linearize_new_links(pat, graph, &closure[ne..], kernel, &mut w.u);
            if !update.have_z {
                w.z.copy_from_slice(&w.u);
                solve(&mut w.z, m, &mut mem);
                update.have_z = true;
            }
            for (d, gk) in w.delta.iter_mut().zip(&w.g) {
                *d = -gk;
            }
            solve(&mut w.delta, 1, &mut mem);
            let solved = update.woodbury(&w.u, &w.z, &mut w.delta, &mut w.small, &mut w.rhs);
            report.factor_seconds += t_factor.elapsed().as_secs_f64();
            if !solved {
                return false;
            }
            apply_step(pat, &graph.poses, &w.delta, &mut w.candidate);
            let new_cost = gradient(pat, &w.candidate, &graph.edges, &closure, kernel, &mut w.g_new);
            // a chord step of H̃ = H + UCUᵀ: (H̃ + D/μ)δ = −g
            let gain = gain_ratio(&w.g, &w.delta, &w.diag, radius, cost - new_cost);
            if !(new_cost.is_finite() && gain > 0.25) {
                return false;
            }
            let converged = (cost - new_cost).abs() <= params.function_tolerance * cost;
            std::mem::swap(&mut graph.poses, &mut w.candidate);
            std::mem::swap(&mut w.g, &mut w.g_new);
            cost = new_cost;
            report.accepted += 1;
            report.final_cost = cost;
            if converged {
                report.termination = Termination::FunctionTolerance;
                return true;
            }
            if max_abs(&w.g) <= params.gradient_tolerance {
                report.termination = Termination::GradientTolerance;
                return true;
            }
        }
        false
    }
}

/// Whether `graph` is `pat`'s graph plus `1..=MAX_LOW_RANK_LINKS` links between its existing poses.
fn low_rank_applies(pat: &Pattern, graph: &PoseGraph) -> bool {
    let ne = pat.endpoints.len();
    pat.n_poses == graph.poses.len()
        && pat.fixed == graph.fixed
        && graph.edges.len() > ne
        && graph.edges.len() - ne <= MAX_LOW_RANK_LINKS
        && pat.endpoints.iter().zip(&graph.edges).all(|(&(a, b), e)| a == e.from && b == e.to)
        && graph.edges[ne..].iter().all(|e| e.from != e.to)
}

/// The new links' rank-`m` term `U C Uᵀ` of one low-rank solve.
struct LowRank {
    /// Variables (rows of `U`).
    n: usize,
    /// `3k` for `k` new links (columns of `U`).
    m: usize,
    /// Per new link: its two variable blocks (`usize::MAX` when fixed) and `C = ρ'·Ω`.
    blocks: Vec<(usize, usize, M3)>,
    /// `Z = A⁻¹U` is computed (at the first iteration; the chord keeps it, like `A`).
    have_z: bool,
}

impl LowRank {
    /// `C = ρ'·Ω` of every new link at the current poses and, before `Z` exists, `U = J_cᵀ`
    /// (column-major `n × m`: column `3k + p` is row `p` of link `k`'s Jacobians `J_i`, `J_j`).
    fn linearize_new_links(
        &mut self,
        pat: &Pattern,
        graph: &PoseGraph,
        closure: &[bool],
        kernel: Kernel,
        u: &mut [f64],
    ) {
        let (n, ne) = (self.n, pat.endpoints.len());
        if !self.have_z {
            u.iter_mut().for_each(|v| *v = 0.0);
        }
        self.blocks.clear();
        for (k, (e, &lc)) in graph.edges[ne..].iter().zip(closure).enumerate() {
            let (f, (ji, jj)) = e.linearize(&graph.poses[e.from], &graph.poses[e.to]);
            let (_, wt) = kernel.eval(e.squared_norm(&f), lc);
            let (vi, vj) = (pat.var[e.from], pat.var[e.to]);
            for p in (0..3).filter(|_| !self.have_z) {
                let col = &mut u[(3 * k + p) * n..(3 * k + p + 1) * n];
                if vi != usize::MAX {
                    col[3 * vi..3 * vi + 3].copy_from_slice(&ji[p]);
                }
                if vj != usize::MAX {
                    col[3 * vj..3 * vj + 3].copy_from_slice(&jj[p]);
                }
            }
            self.blocks.push((vi, vj, e.information.map(|row| row.map(|v| v * wt))));
        }
    }

    /// `Uᵀx` on column `3k + p` of `U`, which is nonzero only on link `k`'s two blocks.
    fn ut_dot(&self, u: &[f64], k: usize, p: usize, x: &[f64]) -> f64 {
        let (vi, vj, _) = self.blocks[k];
        let col = &u[(3 * k + p) * self.n..(3 * k + p + 1) * self.n];
        [vi, vj]
            .into_iter()
            .filter(|&v| v != usize::MAX)
            .map(|v| (0..3).map(|a| col[3 * v + a] * x[3 * v + a]).sum::<f64>())
            .sum()
    }

    /// With `delta = y = A⁻¹(−g)` and `z = Z`: solves `(I + C·UᵀZ) t = C·Uᵀy` (`small`, `rhs`) and
    /// sets `delta = y − Z t`; `false` when the small system is singular or the step is not finite.
    fn woodbury(&self, u: &[f64], z: &[f64], delta: &mut [f64], small: &mut [f64], rhs: &mut [f64]) -> bool {
        let (n, m) = (self.n, self.m);
        for b in 0..=m {
            let x: &[f64] = if b < m { &z[b * n..(b + 1) * n] } else { delta };
            for (k, &(_, _, c)) in self.blocks.iter().enumerate() {
                let cq = mat_vec(&c, &[0, 1, 2].map(|p| self.ut_dot(u, k, p, x)));
                for p in 0..3 {
                    if b < m {
                        small[b * m + 3 * k + p] = cq[p] + if 3 * k + p == b { 1.0 } else { 0.0 };
                    } else {
                        rhs[3 * k + p] = cq[p];
                    }
                }
            }
        }
        if !solve_dense(small, rhs, m) {
            return false;
        }
        for (b, &tb) in rhs.iter().enumerate() {
            for (d, zb) in delta.iter_mut().zip(&z[b * n..(b + 1) * n]) {
                *d -= zb * tb;
            }
        }
        delta.iter().all(|v| v.is_finite())
    }
}

/// Closures whose `H⁻¹ Jᵀ` one batch of triangular solves of [`Solver::innovation_chi2`] computes.
const INNOVATION_BATCH: usize = 16;

impl Solver {
    /// The χ² of each loop closure in `candidates` (`(edge, in the graph)`) against the last solve of
    /// `graph` (the graph this solver last factored): with the residual `r` at the current poses,
    /// `P = J H⁻¹ Jᵀ` (`H⁻¹` from the kept factorisation of `H + D/μ`; the damping of a converged
    /// solve is negligible; `J` the closure's Jacobian: `UᵀZ` of the low-rank step) and `W = ρ'·Ω`
    /// its IRLS weight in `H` (`0` for one not in the graph), the leave-one-out innovation
    ///
    /// ```text
    /// r₋ = (I − P W)⁻¹ r,   S = Ω⁻¹ + (I − P W)⁻¹ P,   χ² = r₋ᵀ S⁻¹ r₋
    /// ```
    ///
    /// (the linearised residual and covariance of the closure against the estimate without it; for a
    /// closure not in the graph `S = J H⁻¹ Jᵀ + Ω⁻¹`). `None` when there is no such factorisation.
    pub(crate) fn innovation_chi2(
        &self,
        graph: &PoseGraph,
        params: &SolverParams,
        candidates: &[(crate::Edge, bool)],
    ) -> Option<Vec<f64>> {
        let pat = self.pattern.as_ref().filter(|p| p.matches(graph))?;
        self.factor?;
        let w = &self.work;
        let n = pat.col_ptr.len() - 1;
        if w.l_values.len() != pat.symbolic.len_val() {
            return None;
        }
        let kernel = Kernel::new(params);
        let llt = LltRef::new(&pat.symbolic, &w.l_values);
        let cols = 3 * INNOVATION_BATCH;
        let mut mem = MemBuffer::try_new(pat.symbolic.solve_in_place_scratch::<f64>(cols, Par::Seq)).ok()?;
        let mut z = vec![0.0; cols * n];
        let mut out = Vec::with_capacity(candidates.len());
        for batch in candidates.chunks(INNOVATION_BATCH) {
            z.iter_mut().for_each(|v| *v = 0.0);
            let mut lin = Vec::with_capacity(batch.len());
            for (c, (e, _)) in batch.iter().enumerate() {
                let (r, (ji, jj)) = e.linearize(&graph.poses[e.from], &graph.poses[e.to]);
                let blocks = [(pat.var[e.from], ji), (pat.var[e.to], jj)];
                for p in 0..3 {
                    for &(v, j) in blocks.iter().filter(|b| b.0 != usize::MAX) {
                        for a in 0..3 {
                            z[(3 * c + p) * n + 3 * v + a] += j[p][a];
                        }
                    }
                }
                lin.push((r, blocks));
            }
            let m = 3 * batch.len();
            llt.solve_in_place_with_conj(
                Conj::No,
                MatMut::from_column_major_slice_mut(&mut z[..m * n], n, m),
                Par::Seq,
                MemStack::new(&mut mem),
            );
            for (c, ((e, included), (r, blocks))) in batch.iter().zip(&lin).enumerate() {
                let mut pm = [[0.0; 3]; 3];
                for (p, row) in pm.iter_mut().enumerate() {
                    for (q, v) in row.iter_mut().enumerate() {
                        for &(b, j) in blocks.iter().filter(|b| b.0 != usize::MAX) {
                            *v += (0..3).map(|a| j[p][a] * z[(3 * c + q) * n + 3 * b + a]).sum::<f64>();
                        }
                    }
                }
                let weight = if *included { kernel.eval(e.squared_norm(r), true).1 } else { 0.0 };
                out.push(crate::consistency::leave_one_out_chi2(&pm, &e.information, weight, r));
            }
        }
        Some(out)
    }
}
