//! A new loop closure solved on the kept factorisation: the Woodbury low-rank update.
use super::linear::{gradient, mat_vec, solve_dense, Kernel, M3};
use super::step::Work;
use super::{SolveReport, Solver, Termination};
use crate::graph::{loop_closures, wrap_pi_lazily, PoseGraph};
use crate::params::SolverParams;
use cogmap_core::Pose2;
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
        let applies = pat.n_poses == graph.poses.len()
            && pat.fixed == graph.fixed
            && graph.edges.len() > ne
            && graph.edges.len() - ne <= MAX_LOW_RANK_LINKS
            && pat.endpoints.iter().zip(&graph.edges).all(|(&(a, b), e)| a == e.from && b == e.to)
            && graph.edges[ne..].iter().all(|e| e.from != e.to);
        let n = pat.col_ptr.len() - 1;
        let w = &mut self.work;
        if !applies || w.l_values.len() != pat.symbolic.len_val() || w.diag.len() != n {
            return false;
        }
        let m = 3 * (graph.edges.len() - ne);
        let Ok(mut mem) = MemBuffer::try_new(pat.symbolic.solve_in_place_scratch::<f64>(m, Par::Seq)) else {
            return false;
        };
        let closure = loop_closures(graph.poses.len(), &graph.edges);
        w.g.resize(n, 0.0);
        w.g_new.resize(n, 0.0);
        w.delta.resize(n, 0.0);
        w.u.resize(n * m, 0.0);
        w.z.resize(n * m, 0.0);
        w.small.resize(m * m, 0.0);
        w.rhs.resize(m, 0.0);
        w.candidate.clone_from(&graph.poses);
        let Work { g, g_new, delta, diag, l_values, candidate, u, z, small, rhs, .. } = w;
        let llt = LltRef::new(&pat.symbolic, l_values);
        let mut cost = gradient(pat, &graph.poses, &graph.edges, &closure, kernel, g);
        report.initial_cost = cost;
        report.final_cost = cost;
        if g.iter().fold(0.0f64, |m, v| m.max(v.abs())) <= params.gradient_tolerance {
            report.termination = Termination::GradientTolerance;
            return true;
        }
        // per new link: its two variable blocks (usize::MAX when fixed) and C = ρ'·Ω
        let mut blocks: Vec<(usize, usize, M3)> = Vec::with_capacity(m / 3);
        let mut have_z = false;
        while report.iterations < params.max_iterations {
            if start.elapsed().as_secs_f64() > params.max_seconds {
                return false;
            }
            report.iterations += 1;
            let t_factor = Instant::now();
            // C = ρ'·Ω at the current poses; U = J_cᵀ (column-major n × m) and Z = A⁻¹U at the first
            // iteration's (the Jacobian turns with θ only: the chord keeps it, like `A`)
            if !have_z {
                u.iter_mut().for_each(|v| *v = 0.0);
            }
            blocks.clear();
            for (k, (e, &lc)) in graph.edges[ne..].iter().zip(&closure[ne..]).enumerate() {
                let (f, (ji, jj)) = e.linearize(&graph.poses[e.from], &graph.poses[e.to]);
                let (_, wt) = kernel.eval(e.squared_norm(&f), lc);
                let (vi, vj) = (pat.var[e.from], pat.var[e.to]);
                for p in (0..3).filter(|_| !have_z) {
                    let col = &mut u[(3 * k + p) * n..(3 * k + p + 1) * n];
                    // column p of J_cᵀ is row p of J_i and J_j
                    if vi != usize::MAX {
                        col[3 * vi..3 * vi + 3].copy_from_slice(&ji[p]);
                    }
                    if vj != usize::MAX {
                        col[3 * vj..3 * vj + 3].copy_from_slice(&jj[p]);
                    }
                }
                blocks.push((vi, vj, e.information.map(|row| row.map(|v| v * wt))));
            }
            // Z = A⁻¹U (once) and y = A⁻¹(−g)
            if !have_z {
                z.copy_from_slice(u);
                llt.solve_in_place_with_conj(
                    Conj::No,
                    MatMut::from_column_major_slice_mut(z, n, m),
                    Par::Seq,
                    MemStack::new(&mut mem),
                );
                have_z = true;
            }
            for (d, gk) in delta.iter_mut().zip(g.iter()) {
                *d = -gk;
            }
            llt.solve_in_place_with_conj(
                Conj::No,
                MatMut::from_column_major_slice_mut(delta, n, 1),
                Par::Seq,
                MemStack::new(&mut mem),
            );
            // S = I + C·UᵀZ (column-major m × m) and rhs = C·Uᵀy; U's column 3k + p is nonzero only on
            // link k's two blocks
            let ut_dot = |k: usize, p: usize, x: &[f64]| -> f64 {
                let (vi, vj, _) = blocks[k];
                let col = &u[(3 * k + p) * n..(3 * k + p + 1) * n];
                let mut s = 0.0;
                for v in [vi, vj].into_iter().filter(|&v| v != usize::MAX) {
                    s += (0..3).map(|a| col[3 * v + a] * x[3 * v + a]).sum::<f64>();
                }
                s
            };
            for b in 0..=m {
                let x: &[f64] = if b < m { &z[b * n..(b + 1) * n] } else { delta };
                for (k, &(_, _, c)) in blocks.iter().enumerate() {
                    let q = [0, 1, 2].map(|p| ut_dot(k, p, x));
                    let cq = mat_vec(&c, &q);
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
                report.factor_seconds += t_factor.elapsed().as_secs_f64();
                return false;
            }
            for (b, &tb) in rhs.iter().enumerate() {
                for (d, zb) in delta.iter_mut().zip(&z[b * n..(b + 1) * n]) {
                    *d -= zb * tb;
                }
            }
            report.factor_seconds += t_factor.elapsed().as_secs_f64();
            if !delta.iter().all(|v| v.is_finite()) {
                return false;
            }
            for (k, p) in graph.poses.iter().enumerate() {
                let v = pat.var[k];
                candidate[k] = if v == usize::MAX {
                    *p
                } else {
                    Pose2::new(p.x + delta[3 * v], p.y + delta[3 * v + 1], wrap_pi_lazily(p.theta + delta[3 * v + 2]))
                };
            }
            let new_cost = gradient(pat, candidate, &graph.edges, &closure, kernel, g_new);
            // model decrease ½(−gᵀδ + δᵀDδ/μ), as for a chord step: (H̃ + D/μ)δ = −g with H̃ = H + UCUᵀ
            let g_delta: f64 = g.iter().zip(delta.iter()).map(|(a, b)| a * b).sum();
            let d_delta: f64 = diag.iter().zip(delta.iter()).map(|(d, x)| d * x * x).sum();
            let model = 0.5 * (-g_delta + d_delta / radius);
            let actual = cost - new_cost;
            let gain = if model > 0.0 { actual / model } else { -1.0 };
            if !(new_cost.is_finite() && gain > 0.25) {
                return false;
            }
            let converged = actual.abs() <= params.function_tolerance * cost;
            std::mem::swap(&mut graph.poses, candidate);
            std::mem::swap(g, g_new);
            cost = new_cost;
            report.accepted += 1;
            report.final_cost = cost;
            if converged {
                report.termination = Termination::FunctionTolerance;
                return true;
            }
            if g.iter().fold(0.0f64, |m, v| m.max(v.abs())) <= params.gradient_tolerance {
                report.termination = Termination::GradientTolerance;
                return true;
            }
        }
        false
    }
}
