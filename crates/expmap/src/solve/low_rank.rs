//! A graph that grew since the last factorisation solved on the kept one: new poses eliminated into a
//! small dense Schur complement on the old poses they touch, and that as a Woodbury low-rank update.
use super::linear::{add_gradient_of, gradient, mul, solve_dense, solve_dense_columns, transpose, Kernel, M3};
use super::pattern::Pattern;
use super::step::{apply_step, gain_ratio, max_abs, Work};
use super::{Converged, Extension, SolveReport, Solver, Termination};
use crate::graph::{loop_closures, PoseGraph};
use crate::params::SolverParams;
use faer::dyn_stack::{MemBuffer, MemStack};
use faer::sparse::linalg::cholesky::LltRef;
use faer::{Conj, MatMut, Par};
use std::time::Instant;

/// At most this many old poses (variable blocks of the kept factorisation) touched by the links appended
/// since the last factorisation ([`Solver::low_rank`]); more, and the grown pattern is factored afresh.
pub(super) const MAX_TOUCHED: usize = 16;
/// At most this many poses appended since the last factorisation ([`Solver::low_rank`]).
pub(super) const MAX_NEW_POSES: usize = 32;
/// A kept step whose cost decrease is more than this fraction of the previous step's is converging
/// too slowly (the kept factorisation no longer models the cost well): the solve factors afresh after
/// it. A chord iteration converging linearly with rate `c` lowers the cost by about `c²` of the step
/// before, so this asks for `c ≤ ½`.
pub(super) const SLOW_CHORD: f64 = 0.25;

impl Solver {
    /// Solves a graph that is the last factored pattern's graph plus appended poses (at most
    /// [`MAX_NEW_POSES`]) and links (at least one; touching at most [`MAX_TOUCHED`] old poses) without a
    /// new symbolic analysis or numeric factorisation. With `x` the old variables, `y` the new ones, `A`
    /// the kept factorisation of `H + D/μ` (of earlier poses) and `E = Σ J_cᵀ W J_c` (`W = ρ'·Ω`) over the
    /// appended links, with `D_y/μ` on the new diagonal, the step solves
    ///
    /// ```text
    /// [A + E_xx   E_xy] [δx]     [g_x]
    /// [E_yx       E_yy] [δy] = − [g_y]
    /// ```
    ///
    /// by eliminating `δy`: `(A + P F Pᵀ) δx = −g_x + P E_xy E_yy⁻¹ g_y` with `F = E_xx − E_xy E_yy⁻¹ E_yx`,
    /// nonzero only on the touched old blocks `T` (`P` selects them), and `δy = −E_yy⁻¹(g_y + E_yx δx)`.
    /// The Woodbury identity in the form that needs no `F⁻¹` gives `δx`:
    ///
    /// ```text
    /// y = A⁻¹ r,  Z = A⁻¹P,  (I + F·PᵀZ) t = F·Pᵀy,  δx = y − Z t
    /// ```
    ///
    /// `Z` does not depend on the poses: its columns are kept with the factorisation and computed once
    /// per touched block (`3` triangular solves), and `E` is linearised afresh at every iteration (dense,
    /// `3(|T| + new) ` square). `A` stays: these are chord steps, kept when their gain ratio exceeds 0.25,
    /// and the solve ends by the function (or gradient) tolerance on a kept step, as a chord step ends it.
    ///
    /// Returns `true` when the solve converged here (`report` filled in, the kept factorisation and
    /// pattern left for the next solve); `false` when it does not apply, a step was poor or converged
    /// too slowly ([`SLOW_CHORD`]), with `graph.poses` at the last accepted step: the caller then factors
    /// the grown pattern afresh.
    pub(super) fn low_rank(
        &mut self,
        graph: &mut PoseGraph,
        params: &SolverParams,
        kernel: Kernel,
        start: Instant,
        report: &mut SolveReport,
        warm: Option<(&Converged, Extension)>,
    ) -> bool {
        let pattern_id = self.pattern_id;
        let (Some(pat), Some(radius)) = (self.pattern.as_mut(), self.factor) else {
            return false;
        };
        let n = pat.col_ptr.len() - 1;
        let w = &mut self.work;
        if !low_rank_applies(pat, graph) || w.l_values.len() != pat.symbolic.len_val() || w.diag.len() != n {
            return false;
        }
        let Some(mut growth) = Growth::new(pat, graph) else { return false };
        let closure = loop_closures(graph.poses.len(), &graph.edges);
        if !w.ensure_z(pat, &growth.touched) {
            return false;
        }
        growth.z_cols = growth.touched.iter().map(|b| w.zc_blocks.iter().position(|c| c == b)).collect();
        let Some(mut mem) = MemBuffer::try_new(pat.symbolic.solve_in_place_scratch::<f64>(1, Par::Seq)).ok() else {
            return false;
        };
        let n_ext = n + 3 * growth.k;
        w.resize_low_rank(n_ext, &graph.poses);
        let mut cost = growth.initial_gradient(pattern_id, graph, &closure, kernel, warm, &mut w.g);
        report.initial_cost = cost;
        report.final_cost = cost;
        if max_abs(&w.g) <= params.gradient_tolerance {
            report.termination = Termination::GradientTolerance;
            return true;
        }
        let mut previous_decrease = f64::INFINITY;
        while report.iterations < params.max_iterations {
            if start.elapsed().as_secs_f64() > params.max_seconds {
                return false;
            }
            report.iterations += 1;
            let t_factor = Instant::now();
            let solved = growth.step(pat, graph, &closure[pat.endpoints.len()..], kernel, radius, w, &mut mem);
            report.factor_seconds += t_factor.elapsed().as_secs_f64();
            if !solved {
                return false;
            }
            apply_step(&growth.var, &graph.poses, &w.delta, &mut w.candidate);
            let new_cost = gradient(&growth.var, &w.candidate, &graph.edges, &closure, kernel, &mut w.g_new);
            // a chord step of H̃ = H ⊕ 0 + E: (H̃ + D/μ)δ = −g
            let gain = gain_ratio(&w.g, &w.delta, &w.diag_ext, radius, cost - new_cost);
            if !(new_cost.is_finite() && gain > 0.25) {
                return false;
            }
            let converged = (cost - new_cost).abs() <= params.function_tolerance * cost;
            let decrease = cost - new_cost;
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
            if decrease > SLOW_CHORD * previous_decrease {
                return false;
            }
            previous_decrease = decrease;
        }
        false
    }
}

/// Whether `graph` is `pat`'s graph plus appended poses and at least one appended link.
fn low_rank_applies(pat: &Pattern, graph: &PoseGraph) -> bool {
    let ne = pat.endpoints.len();
    graph.poses.len() >= pat.n_poses
        && graph.poses.len() - pat.n_poses <= MAX_NEW_POSES
        && pat.fixed == graph.fixed
        && graph.edges.len() > ne
        && pat.endpoints.iter().zip(&graph.edges).all(|(&(a, b), e)| a == e.from && b == e.to)
        && pat.offsets_match(graph)
        && graph.edges[ne..].iter().all(|e| e.from != e.to)
}

/// What the graph gained since the kept factorisation.
struct Growth {
    /// Variable block of every pose: the pattern's for the old poses, `n/3 + j` for appended pose `j`.
    var: Vec<usize>,
    /// Old variable blocks the appended links touch (`T`), in order of first appearance.
    touched: Vec<usize>,
    /// Per touched block: its column block in the kept `Z` ([`Work::zc`]).
    z_cols: Vec<Option<usize>>,
    /// Old variable blocks (`n/3`).
    nv: usize,
    /// Appended poses.
    k: usize,
}

impl Growth {
    /// The growth of `graph` over `pat`; `None` when it touches more than [`MAX_TOUCHED`] old blocks.
    fn new(pat: &Pattern, graph: &PoseGraph) -> Option<Growth> {
        let nv = (pat.col_ptr.len() - 1) / 3;
        let k = graph.poses.len() - pat.n_poses;
        let mut var = pat.var.clone();
        var.extend(nv..nv + k);
        let mut touched = Vec::new();
        for e in &graph.edges[pat.endpoints.len()..] {
            for v in [var[e.from], var[e.to]].into_iter().chain(e.offset.map(|o| var[o.vertex])) {
                if v < nv && !touched.contains(&v) {
                    touched.push(v);
                }
            }
        }
        (touched.len() <= MAX_TOUCHED).then_some(Growth { var, touched, z_cols: Vec::new(), nv, k })
    }

    /// The cost and gradient `g` at the start: the last converged solve's gradient (when it is of these
    /// poses, in this layout) plus that of the appended edges, else over every edge.
    fn initial_gradient(
        &self,
        pattern_id: u64,
        graph: &PoseGraph,
        closure: &[bool],
        kernel: Kernel,
        warm: Option<(&Converged, Extension)>,
        g: &mut [f64],
    ) -> f64 {
        if let Some((c, x)) = warm {
            let appended = c.poses.len().checked_sub(self.var.len() - self.k);
            let layout = appended.map(|a| 3 * (self.nv + a));
            if let Some((_, kept)) = c.gradient.as_ref().filter(|(id, v)| *id == pattern_id && Some(v.len()) == layout)
            {
                g[..kept.len()].copy_from_slice(kept);
                g[kept.len()..].iter_mut().for_each(|v| *v = 0.0);
                let ne = c.edges.len();
                add_gradient_of(&self.var, &graph.poses, &graph.edges[ne..], &closure[ne..], kernel, g);
                return x.cost;
            }
        }
        gradient(&self.var, &graph.poses, &graph.edges, closure, kernel, g)
    }

    /// The local block of variable block `v` in `E` (touched old blocks first, then the new ones).
    fn local(&self, v: usize) -> Option<usize> {
        if v == usize::MAX {
            None
        } else if v >= self.nv {
            Some(self.touched.len() + v - self.nv)
        } else {
            self.touched.iter().position(|&t| t == v)
        }
    }

    /// One step into `w.delta` (length `n + 3k`), with `w.diag_ext` the scaling `D` it was damped by.
    #[allow(clippy::too_many_arguments)]
    fn step(
        &self,
        pat: &Pattern,
        graph: &PoseGraph,
        closure: &[bool],
        kernel: Kernel,
        radius: f64,
        w: &mut Work,
        mem: &mut MemBuffer,
    ) -> bool {
        let n = 3 * self.nv;
        let e_mat = self.assemble(pat, graph, closure, kernel, radius, w);
        let Some(schur) = self.eliminate_new(&e_mat, &w.g[n..]) else { return false };
        // r = −g_x + P E_xy v, then y = A⁻¹ r
        for (d, gk) in w.delta[..n].iter_mut().zip(&w.g) {
            *d = -gk;
        }
        for (l, &b) in self.touched.iter().enumerate() {
            for a in 0..3 {
                w.delta[3 * b + a] += schur.e_xy_v[3 * l + a];
            }
        }
        let llt = LltRef::new(&pat.symbolic, &w.l_values);
        let rhs = MatMut::from_column_major_slice_mut(&mut w.delta[..n], n, 1);
        llt.solve_in_place_with_conj(Conj::No, rhs, Par::Seq, MemStack::new(mem));
        if !self.woodbury(&schur.f, &w.zc, &mut w.delta[..n]) {
            return false;
        }
        // δy = −v − X δx_T
        let (tx, ty) = (3 * self.touched.len(), 3 * self.k);
        for r in 0..ty {
            let xd: f64 = (0..tx).map(|c| schur.x[c * ty + r] * w.delta[self.row(c)]).sum();
            w.delta[n + r] = -schur.v[r] - xd;
        }
        w.delta.iter().all(|x| x.is_finite())
    }

    /// Row of `δx` of column `c` of the touched blocks (`P`'s column `c`).
    fn row(&self, c: usize) -> usize {
        3 * self.touched[c / 3] + c % 3
    }

    /// `E` over the local blocks (column-major, `3(|T| + k)` square) at the current poses, with `D_y/μ`
    /// on the new diagonal; `w.diag_ext` becomes the kept `D` followed by `D_y`.
    fn assemble(
        &self,
        pat: &Pattern,
        graph: &PoseGraph,
        closure: &[bool],
        kernel: Kernel,
        radius: f64,
        w: &mut Work,
    ) -> Vec<f64> {
        let dim = 3 * (self.touched.len() + self.k);
        let mut e_mat = vec![0.0; dim * dim];
        for (e, &lc) in graph.edges[pat.endpoints.len()..].iter().zip(closure) {
            let (f, (ji, jj), jo) = e.linearize_at(&graph.poses);
            let (_, wt) = kernel.eval(e.squared_norm(&f), lc);
            let om: M3 = e.information.map(|row| row.map(|v| v * wt));
            let mut blocks = vec![(self.local(self.var[e.from]), ji), (self.local(self.var[e.to]), jj)];
            if let (Some(o), Some(jo)) = (e.offset, jo) {
                // the revisit's offset vertex: a third block, and its prior on its diagonal
                let lo = self.local(self.var[o.vertex]);
                blocks.push((lo, jo));
                if let Some(lo) = lo {
                    for (a, p) in o.prior.iter().enumerate() {
                        e_mat[(3 * lo + a) * dim + 3 * lo + a] += p;
                    }
                }
            }
            for &(la, ja) in &blocks {
                let Some(la) = la else { continue };
                let jat_om = mul(&transpose(&ja), &om);
                for &(lb, jb) in &blocks {
                    let Some(lb) = lb else { continue };
                    for (a, row) in mul(&jat_om, &jb).iter().enumerate() {
                        for (b, &x) in row.iter().enumerate() {
                            e_mat[(3 * lb + b) * dim + 3 * la + a] += x;
                        }
                    }
                }
            }
        }
        w.diag_ext.clear();
        w.diag_ext.extend_from_slice(&w.diag);
        for a in 3 * self.touched.len()..dim {
            let d = e_mat[a * dim + a].clamp(1e-6, 1e32);
            w.diag_ext.push(d);
            e_mat[a * dim + a] += d / radius;
        }
        e_mat
    }

    /// Eliminates the new variables from `E` (`g_y` their gradient): `E_yy [X | v] = [E_yx | g_y]`,
    /// `F = E_xx − E_xy X` and `E_xy v`. `None` when `E_yy` is singular.
    fn eliminate_new(&self, e_mat: &[f64], g_y: &[f64]) -> Option<Schur> {
        let (tx, ty) = (3 * self.touched.len(), 3 * self.k);
        let dim = tx + ty;
        let e_at = |r: usize, c: usize| e_mat[c * dim + r];
        let mut q: Vec<f64> = (0..ty * ty).map(|i| e_at(tx + i % ty, tx + i / ty)).collect();
        let mut xv: Vec<f64> =
            (0..ty * (tx + 1)).map(|i| if i / ty < tx { e_at(tx + i % ty, i / ty) } else { g_y[i % ty] }).collect();
        if ty > 0 && !solve_dense_columns(&mut q, &mut xv, ty, tx + 1) {
            return None;
        }
        let v = xv.split_off(ty * tx);
        let dot_y = |r: usize, col: &[f64]| (0..ty).map(|i| e_at(r, tx + i) * col[i]).sum::<f64>();
        let mut f: Vec<f64> = (0..tx * tx).map(|i| e_at(i % tx, i / tx)).collect();
        for c in 0..tx {
            for r in 0..tx {
                f[c * tx + r] -= dot_y(r, &xv[c * ty..(c + 1) * ty]);
            }
        }
        let e_xy_v = (0..tx).map(|r| dot_y(r, &v)).collect();
        Some(Schur { f, x: xv, v, e_xy_v })
    }

    /// With `delta = y = A⁻¹r` and `zc` the kept `Z = A⁻¹P` columns: solves `(I + F·PᵀZ) t = F·Pᵀy`
    /// and sets `delta = y − Z t`; `false` when the small system is singular.
    fn woodbury(&self, f: &[f64], zc: &[f64], delta: &mut [f64]) -> bool {
        let (n, tx) = (delta.len(), 3 * self.touched.len());
        if tx == 0 {
            return true;
        }
        let z_col = |c: usize| {
            let block = self.z_cols[c / 3].unwrap_or(0);
            &zc[(3 * block + c % 3) * n..(3 * block + c % 3 + 1) * n]
        };
        let mut small = vec![0.0; tx * tx];
        for c in 0..tx {
            let zc = z_col(c);
            for r in 0..tx {
                let fz: f64 = (0..tx).map(|i| f[i * tx + r] * zc[self.row(i)]).sum();
                small[c * tx + r] = fz + if r == c { 1.0 } else { 0.0 };
            }
        }
        let mut t: Vec<f64> = (0..tx).map(|r| (0..tx).map(|i| f[i * tx + r] * delta[self.row(i)]).sum()).collect();
        if !solve_dense(&mut small, &mut t, tx) {
            return false;
        }
        for (c, &tc) in t.iter().enumerate() {
            for (d, z) in delta.iter_mut().zip(z_col(c)) {
                *d -= z * tc;
            }
        }
        true
    }
}

/// The new variables eliminated from `E` ([`Growth::eliminate_new`]).
struct Schur {
    /// `F = E_xx − E_xy E_yy⁻¹ E_yx` (column-major `3|T|` square).
    f: Vec<f64>,
    /// `X = E_yy⁻¹ E_yx` (column-major `3k × 3|T|`).
    x: Vec<f64>,
    /// `v = E_yy⁻¹ g_y`.
    v: Vec<f64>,
    /// `E_xy v`.
    e_xy_v: Vec<f64>,
}

impl Work {
    /// Makes the kept `Z = A⁻¹P` ([`Work::zc`]) hold the columns of every block of `touched`: three
    /// triangular solves per block not there yet. `false` when scratch memory is not available.
    pub(super) fn ensure_z(&mut self, pat: &mut Pattern, touched: &[usize]) -> bool {
        let n = pat.col_ptr.len() - 1;
        let missing: Vec<usize> = touched.iter().copied().filter(|b| !self.zc_blocks.contains(b)).collect();
        if missing.is_empty() {
            return true;
        }
        let m = 3 * missing.len();
        let Ok(mut mem) = MemBuffer::try_new(pat.symbolic.solve_in_place_scratch::<f64>(m, Par::Seq)) else {
            return false;
        };
        let old = self.zc.len();
        self.zc.resize(old + m * n, 0.0);
        for (l, &b) in missing.iter().enumerate() {
            for a in 0..3 {
                self.zc[old + (3 * l + a) * n + 3 * b + a] = 1.0;
            }
        }
        let llt = LltRef::new(&pat.symbolic, &self.l_values);
        let x = MatMut::from_column_major_slice_mut(&mut self.zc[old..], n, m);
        llt.solve_in_place_with_conj(Conj::No, x, Par::Seq, MemStack::new(&mut mem));
        self.zc_blocks.extend(missing);
        true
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
