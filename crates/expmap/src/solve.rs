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
//! `LevenbergMarquardtStrategy`: start at `1e4`; on a step with gain ratio `ρ > 1e-3`,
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
//! A graph that only gained up to 8 links between existing poses since the last factorisation (a new
//! loop closure) is solved without a new pattern: each link adds `J_cᵀ W J_c`, a rank-3 term `U C Uᵀ`,
//! to the normal equations, and the step of the kept factorisation `A` plus that term follows from the
//! Woodbury identity `(A + U C Uᵀ)⁻¹ = A⁻¹ − A⁻¹U (C⁻¹ + UᵀA⁻¹U)⁻¹ UᵀA⁻¹` (used as
//! `δ = y − Z (I + C·UᵀZ)⁻¹ C·Uᵀy`, `y = −A⁻¹g`, `Z = A⁻¹U`: no `C⁻¹`); these are chord steps under the
//! same acceptance, and a poor one hands over to a fresh factorisation of the grown pattern
//! ([`Solver::solve`]).
use crate::graph::{loop_closures, wrap_pi_lazily, Edge, PoseGraph};
use crate::params::{dcs, Backend, Loss, SolverParams};
use cogmap_core::Pose2;
use faer::dyn_stack::{MemBuffer, MemStack, StackReq};
use faer::linalg::cholesky::llt::factor::LltRegularization;
use faer::sparse::linalg::amd;
use faer::sparse::linalg::cholesky::{factorize_symbolic_cholesky, LltRef, SymbolicCholesky, SymmetricOrdering};
use faer::sparse::{SparseColMatRef, SymbolicSparseColMat, SymbolicSparseColMatRef};
use faer::{Conj, MatMut, Par, Side};
use serde::{Deserialize, Serialize};
use std::time::Instant;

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

/// Position of one 3×3 block of `H` in the value array.
#[derive(Debug, Clone, Copy)]
enum Slot {
    /// The block involves the fixed pose: dropped.
    None,
    /// Diagonal block of variable `v`.
    Diag(usize),
    /// Off-diagonal block stored at column block `c`, `pos`-th neighbour; `transposed` when the edge's
    /// `from` variable is the column (the stored block is `H_ijᵀ`).
    Off { c: usize, pos: usize, transposed: bool },
}

/// The sparsity pattern of `H` for one graph shape, with its symbolic Cholesky factorisation.
struct Pattern {
    n_poses: usize,
    fixed: usize,
    endpoints: Vec<(usize, usize)>,
    /// Variable block of each pose (`usize::MAX` for the fixed one).
    var: Vec<usize>,
    col_ptr: Vec<usize>,
    /// The upper triangle of `H` (`col_ptr` again and the row indices), checked once.
    structure: SymbolicSparseColMat<usize>,
    /// Neighbour count (blocks above the diagonal) of each column block.
    n_above: Vec<usize>,
    /// Per edge: `(ii, jj, ij)` slots.
    slots: Vec<(Slot, Slot, Slot)>,
    /// Per edge: a loop closure ([`PoseGraph::loop_closures`]), guarded by DCS.
    closure: Vec<bool>,
    /// Elimination order of the variable blocks (`order[k]` is eliminated `k`-th).
    order: Vec<usize>,
    symbolic: SymbolicCholesky<usize>,
    mem: MemBuffer,
}

impl std::fmt::Debug for Pattern {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Pattern")
            .field("n_poses", &self.n_poses)
            .field("n_edges", &self.endpoints.len())
            .field("nnz_upper", &self.structure.row_idx().len())
            .field("nnz_factor", &self.symbolic.len_val())
            .finish_non_exhaustive()
    }
}

impl Pattern {
    fn matches(&self, graph: &PoseGraph) -> bool {
        self.n_poses == graph.poses.len()
            && self.fixed == graph.fixed
            && self.endpoints.len() == graph.edges.len()
            && self.endpoints.iter().zip(&graph.edges).all(|(&(a, b), e)| a == e.from && b == e.to)
    }

    /// The pattern of `graph`, ordered by AMD, or by `reuse` (a previous pattern's [`order`](Self::order),
    /// which must be a permutation of `0..reuse.len()` with `reuse.len()` ≤ the variable count). The
    /// variables are numbered in elimination order, so `H` is assembled already permuted and faer's
    /// factorisation and solves (identity ordering) permute nothing per iteration.
    fn build(graph: &PoseGraph, reuse: Option<&[usize]>) -> Option<Pattern> {
        let n_poses = graph.poses.len();
        let mut var = vec![usize::MAX; n_poses];
        let mut nv = 0;
        for (k, v) in var.iter_mut().enumerate() {
            if k != graph.fixed {
                *v = nv;
                nv += 1;
            }
        }
        if nv == 0 {
            return None;
        }
        let blocks_above = |var: &[usize]| {
            let mut above: Vec<Vec<usize>> = vec![Vec::new(); nv];
            for e in &graph.edges {
                let (a, b) = (var[e.from], var[e.to]);
                if a != usize::MAX && b != usize::MAX && a != b {
                    above[a.max(b)].push(a.min(b));
                }
            }
            for list in &mut above {
                list.sort_unstable();
                list.dedup();
            }
            above
        };
        // AMD on the graph of 3×3 blocks (9× fewer entries than the scalar pattern, and a pose's three
        // columns stay together); or the caller's ordering of the first variables, the new ones appended
        // (eliminated last)
        let fwd: Vec<usize> = match reuse {
            Some(old) if old.len() <= nv => old.iter().copied().chain(old.len()..nv).collect(),
            _ => {
                let above = blocks_above(&var);
                let mut block_ptr = Vec::with_capacity(nv + 1);
                let mut block_idx = Vec::new();
                block_ptr.push(0);
                for (c, list) in above.iter().enumerate() {
                    block_idx.extend_from_slice(list);
                    block_idx.push(c);
                    block_ptr.push(block_idx.len());
                }
                let (mut fwd, mut inv) = (vec![0usize; nv], vec![0usize; nv]);
                let blocks = SymbolicSparseColMatRef::new_checked(nv, nv, &block_ptr, None, &block_idx);
                let mut mem = MemBuffer::try_new(amd::order_scratch::<usize>(nv, block_idx.len())).ok()?;
                amd::order(&mut fwd, &mut inv, blocks, amd::Control::default(), MemStack::new(&mut mem)).ok()?;
                fwd
            }
        };
        let mut position = vec![usize::MAX; nv];
        for (k, &v) in fwd.iter().enumerate() {
            position[v] = k;
        }
        if position.contains(&usize::MAX) {
            return None;
        }
        for v in var.iter_mut().filter(|v| **v != usize::MAX) {
            *v = position[*v];
        }
        let above = blocks_above(&var);
        let n = 3 * nv;
        let mut col_ptr = Vec::with_capacity(n + 1);
        let mut row_idx = Vec::new();
        col_ptr.push(0);
        for (c, list) in above.iter().enumerate() {
            for b in 0..3 {
                for &r in list {
                    row_idx.extend([3 * r, 3 * r + 1, 3 * r + 2]);
                }
                row_idx.extend((0..=b).map(|a| 3 * c + a));
                col_ptr.push(row_idx.len());
            }
        }
        let slots = graph
            .edges
            .iter()
            .map(|e| {
                let (a, b) = (var[e.from], var[e.to]);
                let diag = |v: usize| if v == usize::MAX { Slot::None } else { Slot::Diag(v) };
                let off = if a == usize::MAX || b == usize::MAX || a == b {
                    Slot::None
                } else {
                    let (r, c) = (a.min(b), a.max(b));
                    let pos = above[c].binary_search(&r).unwrap_or(0);
                    Slot::Off { c, pos, transposed: a > b }
                };
                if a == b {
                    (diag(a), Slot::None, Slot::None)
                } else {
                    (diag(a), diag(b), off)
                }
            })
            .collect();
        let n_above = above.iter().map(Vec::len).collect();
        let structure = SymbolicSparseColMat::new_checked(n, n, col_ptr.clone(), None, row_idx);
        let symbolic = factorize_symbolic_cholesky(
            structure.as_ref(),
            Side::Upper,
            SymmetricOrdering::Identity,
            Default::default(),
        )
        .ok()?;
        let req = StackReq::any_of(&[
            symbolic.factorize_numeric_llt_scratch::<f64>(Par::Seq, Default::default()),
            symbolic.solve_in_place_scratch::<f64>(1, Par::Seq),
        ]);
        let mem = MemBuffer::try_new(req).ok()?;
        Some(Pattern {
            n_poses,
            fixed: graph.fixed,
            endpoints: graph.edges.iter().map(|e| (e.from, e.to)).collect(),
            var,
            col_ptr,
            structure,
            n_above,
            slots,
            closure: loop_closures(n_poses, &graph.edges),
            order: fwd,
            symbolic,
            mem,
        })
    }

    /// Index of entry `(a, b)` of the diagonal block of `v` (upper triangle, `a ≤ b`).
    fn diag_index(&self, v: usize, a: usize, b: usize) -> usize {
        self.col_ptr[3 * v + b] + 3 * self.n_above[v] + a
    }

    fn add_block(&self, values: &mut [f64], slot: Slot, m: &[[f64; 3]; 3]) {
        match slot {
            Slot::None => {}
            Slot::Diag(v) => {
                for (a, row) in m.iter().enumerate() {
                    for (b, &x) in row.iter().enumerate().skip(a) {
                        values[self.diag_index(v, a, b)] += x;
                    }
                }
            }
            Slot::Off { c, pos, transposed } => {
                #[allow(clippy::needless_range_loop)] // b indexes both the column and m's second axis
                for b in 0..3 {
                    let base = self.col_ptr[3 * c + b] + 3 * pos;
                    for a in 0..3 {
                        values[base + a] += if transposed { m[b][a] } else { m[a][b] };
                    }
                }
            }
        }
    }
}

/// The per-edge loss of the solver: the paper's `ρ` on every link, and on loop closures the DCS guard
/// `ψ(ρ)` on top ([`dcs`]).
#[derive(Debug, Clone, Copy, PartialEq)]
struct Kernel {
    loss: Loss,
    phi: f64,
}

impl Kernel {
    fn new(params: &SolverParams) -> Kernel {
        Kernel { loss: params.loss, phi: params.dcs_phi }
    }

    /// `(loss term, IRLS weight)` of an edge with squared weighted residual `s`.
    fn eval(self, s: f64, closure: bool) -> (f64, f64) {
        let (rho, w) = self.loss.eval(s);
        if closure {
            let (psi, dpsi) = dcs(self.phi, rho);
            (psi, dpsi * w)
        } else {
            (rho, w)
        }
    }

    /// The objective `½ Σ ρ_k(‖f_k‖²_Ω)` over `edges` at `poses`.
    fn cost(self, poses: &[Pose2], edges: &[Edge], closure: &[bool]) -> f64 {
        0.5 * edges
            .iter()
            .zip(closure)
            .map(|(e, &lc)| self.eval(e.squared_norm(&e.residual(&poses[e.from], &poses[e.to])), lc).0)
            .sum::<f64>()
    }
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
    work: Work,
}

/// At most this many links appended since the last factorisation are solved by the low-rank update
/// ([`Solver::low_rank`]); more, and the grown pattern is factored afresh.
const MAX_LOW_RANK_LINKS: usize = 8;

/// The graph size and fill when AMD last ran.
#[derive(Debug, Clone, Copy)]
struct AmdRecord {
    n_vars: usize,
    fill: f64,
}

/// Buffers reused between solves.
#[derive(Debug, Default)]
struct Work {
    h: Vec<f64>,
    a: Vec<f64>,
    g: Vec<f64>,
    g_new: Vec<f64>,
    delta: Vec<f64>,
    diag: Vec<f64>,
    l_values: Vec<f64>,
    candidate: Vec<Pose2>,
    /// Low-rank update: `U` and `Z = A⁻¹U` (column-major, `n × 3k`), `G = UᵀZ`, `S = I + CG`.
    u: Vec<f64>,
    z: Vec<f64>,
    small: Vec<f64>,
    rhs: Vec<f64>,
}

type M3 = [[f64; 3]; 3];

fn mul(a: &M3, b: &M3) -> M3 {
    let mut r = [[0.0; 3]; 3];
    for i in 0..3 {
        for j in 0..3 {
            r[i][j] = (0..3).map(|k| a[i][k] * b[k][j]).sum();
        }
    }
    r
}

fn transpose(a: &M3) -> M3 {
    let mut r = [[0.0; 3]; 3];
    for i in 0..3 {
        for j in 0..3 {
            r[i][j] = a[j][i];
        }
    }
    r
}

fn mat_vec(a: &M3, v: &[f64; 3]) -> [f64; 3] {
    [0, 1, 2].map(|i| a[i][0] * v[0] + a[i][1] * v[1] + a[i][2] * v[2])
}

/// Solves the dense column-major `m × m` system `a x = b` in place (`b` becomes `x`) by Gaussian
/// elimination with partial pivoting; `false` when `a` is singular to working precision.
fn solve_dense(a: &mut [f64], b: &mut [f64], m: usize) -> bool {
    for c in 0..m {
        let Some(p) = (c..m).max_by(|&i, &j| a[c * m + i].abs().total_cmp(&a[c * m + j].abs())) else {
            return false;
        };
        let pivot = a[c * m + p];
        if pivot.is_nan() || pivot.abs() <= 1e-300 {
            return false;
        }
        if p != c {
            for col in c..m {
                a.swap(col * m + c, col * m + p);
            }
            b.swap(c, p);
        }
        for r in c + 1..m {
            let f = a[c * m + r] / pivot;
            if f != 0.0 {
                for col in c + 1..m {
                    a[col * m + r] -= f * a[col * m + c];
                }
                b[r] -= f * b[c];
            }
        }
    }
    for c in (0..m).rev() {
        let x = b[c] / a[c * m + c];
        b[c] = x;
        for r in 0..c {
            b[r] -= a[c * m + r] * x;
        }
    }
    b.iter().all(|v| v.is_finite())
}

/// `g_v += Jᵀ·gf` for variable block `v` (nothing for the fixed pose).
fn add_gradient(g: &mut [f64], v: usize, j: &M3, gf: &[f64; 3]) {
    if v != usize::MAX {
        let gv = mat_vec(&transpose(j), gf);
        for a in 0..3 {
            g[3 * v + a] += gv[a];
        }
    }
}

impl Solver {
    /// A solver with no cached pattern.
    pub fn new() -> Solver {
        Solver::default()
    }

    /// The cost and gradient `g` at `poses`, without `H`.
    fn gradient(
        pat: &Pattern,
        poses: &[Pose2],
        edges: &[Edge],
        closure: &[bool],
        kernel: Kernel,
        g: &mut [f64],
    ) -> f64 {
        g.iter_mut().for_each(|v| *v = 0.0);
        let mut cost = 0.0;
        for (e, &lc) in edges.iter().zip(closure) {
            let (f, (ji, jj)) = e.linearize(&poses[e.from], &poses[e.to]);
            let (rho, w) = kernel.eval(e.squared_norm(&f), lc);
            cost += 0.5 * rho;
            let of = mat_vec(&e.information, &f);
            let gf = [w * of[0], w * of[1], w * of[2]];
            add_gradient(g, pat.var[e.from], &ji, &gf);
            if e.from != e.to {
                add_gradient(g, pat.var[e.to], &jj, &gf);
            }
        }
        cost
    }

    /// Fills the upper triangle of `H`, `g` and the LM scaling `diag = clamp(diag H, 1e-6, 1e32)` at
    /// `graph.poses`; returns the cost.
    fn linearize(
        pat: &Pattern,
        graph: &PoseGraph,
        kernel: Kernel,
        h: &mut [f64],
        g: &mut [f64],
        diag: &mut [f64],
    ) -> f64 {
        h.iter_mut().for_each(|v| *v = 0.0);
        g.iter_mut().for_each(|v| *v = 0.0);
        let mut cost = 0.0;
        let poses = &graph.poses;
        for ((e, &(sii, sjj, sij)), &lc) in graph.edges.iter().zip(&pat.slots).zip(&pat.closure) {
            let (f, (ji, jj)) = e.linearize(&poses[e.from], &poses[e.to]);
            let (rho, w) = kernel.eval(e.squared_norm(&f), lc);
            cost += 0.5 * rho;
            // IRLS (Ceres' choice for ρ'' < 0): gradient ρ'·JᵀΩf, Hessian ρ'·JᵀΩJ
            let om = e.information.map(|row| row.map(|v| v * w));
            let gf = mat_vec(&om, &f);
            let jit_om = mul(&transpose(&ji), &om);
            pat.add_block(h, sii, &mul(&jit_om, &ji));
            add_gradient(g, pat.var[e.from], &ji, &gf);
            if e.from != e.to {
                pat.add_block(h, sjj, &mul(&mul(&transpose(&jj), &om), &jj));
                pat.add_block(h, sij, &mul(&jit_om, &jj));
                add_gradient(g, pat.var[e.to], &jj, &gf);
            }
        }
        for (k, d) in diag.iter_mut().enumerate() {
            *d = h[pat.col_ptr[k + 1] - 1].clamp(1e-6, 1e32);
        }
        cost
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

    /// Whether `graph` is the last converged solution plus edges (and poses) whose added cost is within
    /// the function tolerance; returns the cost then. Re-solving could lower the cost by no more than what
    /// was added plus what the converged solve left, so the solve has converged at its start.
    fn extends_converged(&self, graph: &PoseGraph, kernel: Kernel, tolerance: f64) -> Option<f64> {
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
        let cost = c.cost + added;
        (added <= tolerance * cost).then_some(cost)
    }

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
    fn low_rank(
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
        let mut cost = Self::gradient(pat, &graph.poses, &graph.edges, &closure, kernel, g);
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
            let new_cost = Self::gradient(pat, candidate, &graph.edges, &closure, kernel, g_new);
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

    /// Optimises `graph` in place by sparse Levenberg–Marquardt, warm-started from its current poses,
    /// holding `graph.fixed` fixed; θ stays wrapped into `(−π, π]`. The objective is Eq. (8) of Zeng et
    /// al. with `params.loss` on every edge and, when `params.dcs_phi > 0`, the DCS guard on the loop
    /// closures ([`PoseGraph::loop_closures`]); the report's costs are of that objective.
    ///
    /// Before any factorisation the solve stops ([`Termination::FunctionTolerance`], 0 iterations) when
    /// the graph is the previous converged solution of this solver plus edges that add at most
    /// `function_tolerance · cost`, and ([`Termination::GradientTolerance`]) when the gradient at the
    /// start is within `gradient_tolerance`.
    ///
    /// When the graph is the last factored graph plus at most 8 new links between its poses, the steps
    /// reuse that factorisation with the new links as a low-rank update (Woodbury identity; no
    /// symbolic analysis, `factorizations` 0); the first poorly predicted step falls back to factoring
    /// the grown pattern from the poses reached.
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
        if let Some(cost) = self.extends_converged(graph, kernel, params.function_tolerance) {
            report.initial_cost = cost;
            report.final_cost = cost;
            report.termination = Termination::FunctionTolerance;
        } else {
            self.converged = None;
            if graph.edges.is_empty() || graph.poses.len() < 2 {
                report.initial_cost = kernel.cost(&graph.poses, &graph.edges, &graph.loop_closures());
                report.final_cost = report.initial_cost;
            } else if !self.low_rank(graph, params, kernel, start, &mut report) {
                self.levenberg_marquardt(graph, params, kernel, start, &mut report, observer);
            }
            if report.termination.converged() {
                self.converged = Some(Converged {
                    poses: graph.poses.clone(),
                    edges: graph.edges.clone(),
                    fixed: graph.fixed,
                    kernel,
                    cost: report.final_cost,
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
            .map(|(e, _)| e.squared_norm(&e.residual(&graph.poses[e.from], &graph.poses[e.to])))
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
            report.symbolic_seconds += t.elapsed().as_secs_f64();
        }
        self.pattern.is_some()
    }

    /// Ceres' `LevenbergMarquardtStrategy` from the current poses: linearise, factor `H + D/μ`, step,
    /// accept on a gain ratio above `1e-3` (then `μ ← μ / max(1/3, 1 − (2ρ − 1)³)`, `ν ← 2`) or shrink
    /// (`μ ← μ/ν`, `ν ← 2ν`), until a tolerance or `max_iterations`.
    fn levenberg_marquardt(
        &mut self,
        graph: &mut PoseGraph,
        params: &SolverParams,
        kernel: Kernel,
        start: Instant,
        report: &mut SolveReport,
        observer: &mut dyn FnMut(&Progress),
    ) {
        if !self.ensure_pattern(graph, report) {
            report.initial_cost = kernel.cost(&graph.poses, &graph.edges, &graph.loop_closures());
            report.final_cost = report.initial_cost;
            return;
        }
        let Some(pat) = self.pattern.as_mut() else { return };
        let w = &mut self.work;
        w.resize(pat, &graph.poses);
        let mut region = TrustRegion::new(params.initial_trust_region_radius);
        let mut cost = Self::linearize(pat, graph, kernel, &mut w.h, &mut w.g, &mut w.diag);
        if report.initial_cost.is_nan() {
            report.initial_cost = cost;
        }
        report.final_cost = cost;
        report.termination = Termination::MaxIterations;
        self.factor = None;
        // `stale`: `h`, `diag` and the factorisation are of earlier poses, `g` of the current ones (a
        // chord step comes next)
        let mut stale = false;
        loop {
            if max_abs(&w.g) <= params.gradient_tolerance {
                report.termination = Termination::GradientTolerance;
                break;
            }
            if report.iterations >= params.max_iterations {
                break;
            }
            if start.elapsed().as_secs_f64() > params.max_seconds {
                report.termination = Termination::TimeBudget;
                break;
            }
            report.iterations += 1;
            let t_factor = Instant::now();
            let chord = stale && self.factor.is_some();
            let solved = if chord {
                w.kept_step(pat)
            } else {
                report.factorizations += 1;
                w.damped_step(pat, region.radius)
            };
            report.factor_seconds += t_factor.elapsed().as_secs_f64();
            if !solved {
                self.factor = None;
                if chord {
                    cost = Self::linearize(pat, graph, kernel, &mut w.h, &mut w.g, &mut w.diag);
                    stale = false;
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
            let actual = cost - new_cost;
            let converged = actual.abs() <= params.function_tolerance * cost;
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
                std::mem::swap(&mut graph.poses, &mut w.candidate);
                stale = params.chord_steps;
                cost = if stale {
                    Self::gradient(pat, &graph.poses, &graph.edges, &pat.closure, kernel, &mut w.g)
                } else {
                    Self::linearize(pat, graph, kernel, &mut w.h, &mut w.g, &mut w.diag)
                };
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
                cost = Self::linearize(pat, graph, kernel, &mut w.h, &mut w.g, &mut w.diag);
                stale = false;
            } else if region.reject() {
                report.termination = Termination::TrustRegionCollapsed;
                break;
            }
        }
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
struct TrustRegion {
    radius: f64,
    decrease: f64,
}

impl TrustRegion {
    fn new(radius: f64) -> TrustRegion {
        TrustRegion { radius, decrease: 2.0 }
    }

    /// After a step with gain ratio `gain`: `μ ← μ / max(1/3, 1 − (2ρ − 1)³)` (at most `1e16`).
    fn accept(&mut self, gain: f64) {
        self.radius = (self.radius / (1.0f64 / 3.0).max(1.0 - (2.0 * gain - 1.0).powi(3))).min(1e16);
        self.decrease = 2.0;
    }

    /// After a rejected step: `μ ← μ/ν`, `ν ← 2ν`; `true` when `μ` fell below `1e-32`.
    fn reject(&mut self) -> bool {
        self.radius /= self.decrease;
        self.decrease *= 2.0;
        self.radius < 1e-32
    }
}

fn max_abs(v: &[f64]) -> f64 {
    v.iter().fold(0.0f64, |m, x| m.max(x.abs()))
}

impl Work {
    /// Sizes the buffers for `pat`; the candidate starts as `poses`.
    fn resize(&mut self, pat: &Pattern, poses: &[Pose2]) {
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
    fn damped_step(&mut self, pat: &mut Pattern, radius: f64) -> bool {
        let n = self.delta.len();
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
    fn kept_step(&mut self, pat: &mut Pattern) -> bool {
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

    /// Ceres' `parameter_tolerance` test: `‖δ‖ ≤ tol·(‖x‖ + tol)`.
    fn step_is_small(&self, poses: &[Pose2], tolerance: f64) -> bool {
        let step = self.delta.iter().map(|v| v * v).sum::<f64>().sqrt();
        let x = poses.iter().map(|p| p.x * p.x + p.y * p.y + p.theta * p.theta).sum::<f64>().sqrt();
        step <= tolerance * (x + tolerance)
    }

    /// Puts `poses ⊕ δ` into `candidate`; returns its cost and the gain ratio against the model
    /// decrease `−gᵀδ − ½δᵀHδ = ½(−gᵀδ + δᵀDδ/μ)` (since `(H + D/μ)δ = −g`).
    fn evaluate_candidate(
        &mut self,
        pat: &Pattern,
        graph: &PoseGraph,
        kernel: Kernel,
        cost: f64,
        radius: f64,
    ) -> (f64, f64) {
        apply_step(pat, &graph.poses, &self.delta, &mut self.candidate);
        let closure = &pat.closure;
        let new_cost = kernel.cost(&self.candidate, &graph.edges, closure);
        let g_delta: f64 = self.g.iter().zip(&self.delta).map(|(a, b)| a * b).sum();
        let d_delta: f64 = self.diag.iter().zip(&self.delta).map(|(d, x)| d * x * x).sum();
        let model = 0.5 * (-g_delta + d_delta / radius);
        let gain = if model > 0.0 { (cost - new_cost) / model } else { -1.0 };
        (new_cost, gain)
    }
}

/// `candidate = poses ⊕ δ` (the fixed pose unchanged, θ wrapped).
fn apply_step(pat: &Pattern, poses: &[Pose2], delta: &[f64], candidate: &mut [Pose2]) {
    for (k, p) in poses.iter().enumerate() {
        let v = pat.var[k];
        candidate[k] = if v == usize::MAX {
            *p
        } else {
            Pose2::new(p.x + delta[3 * v], p.y + delta[3 * v + 1], wrap_pi_lazily(p.theta + delta[3 * v + 2]))
        };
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
            if !lc || e.from >= graph.poses.len() || e.to >= graph.poses.len() {
                return false;
            }
            let s = e.squared_norm(&e.residual(&graph.poses[e.from], &graph.poses[e.to]));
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
    use super::*;
    use crate::graph::Edge;
    use cogmap_core::angle;

    const I3: [[f64; 3]; 3] = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];

    /// A closed square of side 1 walked anticlockwise: four odometry links and the closing link 3 → 0
    /// (exact), with the poses perturbed and the closing measurement off by (0.2, −0.1, 0.05).
    fn square(closure_error: Pose2) -> PoseGraph {
        use std::f64::consts::FRAC_PI_2;
        let step = Pose2::new(1.0, 0.0, FRAC_PI_2);
        let mut edges: Vec<Edge> = (0..3).map(|k| Edge { from: k, to: k + 1, delta: step, information: I3 }).collect();
        edges.push(Edge {
            from: 3,
            to: 0,
            delta: Pose2::new(1.0 + closure_error.x, closure_error.y, FRAC_PI_2 + closure_error.theta),
            information: I3,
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
        g.edges.push(Edge { from: 1, to: 3, delta: Pose2::new(1.0, 1.0, std::f64::consts::PI), information: I3 });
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
        g.edges.push(Edge { from: 2, to: 4, delta: d, information: I3 });
        let before = g.poses.clone();
        let r = s.solve(&mut g, &params);
        assert_eq!((r.iterations, r.termination), (0, Termination::FunctionTolerance), "{r:?}");
        assert_eq!(g.poses, before);
        assert!((r.final_cost - first.final_cost).abs() < 1e-12);
        // a closure 4 → 0 that disagrees by 0.3 m is solved
        g.edges.push(Edge { from: 4, to: 0, delta: Pose2::new(0.3, 0.0, 0.0), information: I3 });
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
                full.edges.push(Edge { from: k, to: k + 1, delta: step, information: I3 });
            }
            if k >= 20 && k % 20 == 0 {
                full.edges.push(Edge { from: k, to: k - 20, delta: Pose2::new(0.05, 0.02, 0.01), information: I3 });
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
                });
            }
            if k >= 10 && k % 10 == 0 {
                g.edges.push(Edge { from: k, to: k - 10, delta: Pose2::new(0.03, -0.02, 0.01), information: I3 });
            }
        }
        let closure = Edge { from: 35, to: 22, delta: Pose2::new(0.05, 0.04, -0.02), information: I3 };
        (g, closure)
    }

    #[test]
    fn the_low_rank_step_equals_the_step_of_the_updated_matrix() {
        let (mut g, closure) = chain_and_new_closure();
        let mut s = Solver::new();
        let params = SolverParams::default();
        s.solve(&mut g, &params);
        assert!(s.factor.is_some(), "a factorisation is kept");
        // the dense A = H + D/μ the kept factorisation is of
        let pat = s.pattern.as_ref().expect("pattern");
        let n = pat.col_ptr.len() - 1;
        let mut dense = vec![0.0; n * n];
        for c in 0..n {
            for k in pat.col_ptr[c]..pat.col_ptr[c + 1] {
                let r = pat.structure.row_idx()[k];
                dense[c * n + r] = s.work.a[k];
                dense[r * n + c] = s.work.a[k];
            }
        }
        g.edges.push(closure);
        // A + J_cᵀ W J_c and g at the warm start, then δ = −(A + J_cᵀ W J_c)⁻¹ g densely
        let closures = loop_closures(g.poses.len(), &g.edges);
        let kernel = Kernel::new(&params);
        let mut grad = vec![0.0; n];
        Solver::gradient(pat, &g.poses, &g.edges, &closures, kernel, &mut grad);
        let (f, (ji, jj)) = closure.linearize(&g.poses[closure.from], &g.poses[closure.to]);
        let (_, wt) = kernel.eval(closure.squared_norm(&f), true);
        let c = closure.information.map(|row| row.map(|v| v * wt));
        let (vi, vj) = (pat.var[closure.from], pat.var[closure.to]);
        let vars = pat.var.clone();
        let blocks = [(vi, ji), (vj, jj)];
        for &(va, ja) in &blocks {
            for &(vb, jb) in &blocks {
                let h = mul(&mul(&transpose(&ja), &c), &jb);
                for a in 0..3 {
                    for b in 0..3 {
                        dense[(3 * vb + b) * n + 3 * va + a] += h[a][b];
                    }
                }
            }
        }
        let mut want: Vec<f64> = grad.iter().map(|v| -v).collect();
        assert!(solve_dense(&mut dense, &mut want, n));
        let before = g.poses.clone();
        let r = s.solve(&mut g, &SolverParams { max_iterations: 1, ..params });
        assert_eq!((r.iterations, r.accepted, r.factorizations), (1, 1, 0), "{r:?}");
        let mut largest = 0.0f64;
        for (k, (p, q)) in g.poses.iter().zip(&before).enumerate() {
            let v = vars[k];
            let got = [p.x - q.x, p.y - q.y, angle::signed_delta(q.theta, p.theta)];
            for a in 0..3 {
                let w = if v == usize::MAX { 0.0 } else { want[3 * v + a] };
                assert!((got[a] - w).abs() < 1e-9, "pose {k}: {got:?} vs {w}");
                largest = largest.max(w.abs());
            }
        }
        assert!(largest > 1e-3, "the step moves the poses: {largest}");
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
        let second = Edge { from: 38, to: 12, delta: Pose2::new(0.0, 0.02, 0.0), information: I3 };
        g.edges.push(second);
        cold.edges.push(second);
        let r2 = s.solve(&mut g, &params);
        let rc2 = solve(&mut cold, &params);
        assert!((r2.final_cost - rc2.final_cost).abs() <= 1e-4 * rc2.final_cost, "{r2:?} vs {rc2:?}");
    }

    fn aligned_rmse_of(a: &[Pose2], b: &[Pose2]) -> f64 {
        let s: f64 = a.iter().zip(b).map(|(p, q)| (p.x - q.x).powi(2) + (p.y - q.y).powi(2)).sum();
        (s / a.len().max(1) as f64).sqrt()
    }
}
