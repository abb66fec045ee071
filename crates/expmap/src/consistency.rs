//! Consistency of loop closures in whitened (χ²) units: each closure against the odometry (the arrival
//! χ² test) and every pair of closures against each other (pairwise consistency maximisation, PCM,
//! Mangelson et al., ICRA 2018), before the robust solve of Eq. (8) of Zeng et al.
//!
//! The odometry is the spanning forest of the graph ([`PoseGraph::loop_closures`] false). Dead reckoning
//! along it gives poses `P̄`; its noise, first order, perturbs them by `δp_k = M(P̄_k) q_k` with
//!
//! ```text
//! M(p) = [[1, 0, −y], [0, 1, x], [0, 0, 1]],   q_v − q_u = M(P̄_v)⁻¹ B(θ̄_u) n_e   (tree edge u → v)
//! ```
//!
//! (`B(θ) = diag(R(θ), 1)`, `n_e ~ N(0, Ω_e⁻¹)` the edge's measurement noise): `q` is the perturbation
//! carried to the origin, a sum of independent terms along the tree, so `Cov(q_x, q_y) = C(lca(x, y))`,
//! the summed `G Ω⁻¹ Gᵀ` from the root to the lowest common ancestor. A rigid motion of all poses is
//! `δp = M(p) q` with one `q`, which leaves the residual of Eq. (9) unchanged, so a closure `i → j` has
//!
//! ```text
//! r_k ≈ r̄_k + K_k (q_j − q_i) + n_k,   K_k = ∂r/∂e_j · M(P̄_j),   S_kk = K_k V_kk K_kᵀ + Ω_k⁻¹
//! ```
//!
//! and two closures the cross-covariance `S_kl = K_k V_kl K_lᵀ`, `V_kl = Cov(q_j − q_i, q_b − q_a)`.
//!
//! - **Arrival test**: closure `k` is rejected when `χ²_k = r̄_kᵀ S_kk⁻¹ r̄_k` exceeds
//!   [`CheckParams::chi2`] (3 degrees of freedom): it disagrees with the odometry alone.
//! - **Pairwise consistency**: the joint `χ²_kl` of `(r_k, r_l)` with the 6×6 `S` minus either
//!   closure's own `χ²` is the χ² (3 dof) of the loop the two closures form with the odometry between
//!   them, given one of them; the pair is consistent when the larger of the two is at most
//!   [`CheckParams::pair_chi2`]. The closures kept are the largest set of mutually consistent ones,
//!   a maximum clique of the consistency graph found greedily (`max_clique`: from each of the 64 — 16
//!   beyond 256 closures — closures of highest degree, add the candidate with most neighbours among
//!   the candidates); the others are rejected.
//! - **Against the estimate**: after the solve without the rejected closures, every closure gets its
//!   leave-one-out innovation χ² against the solution, `S = J H⁻¹ Jᵀ + Ω⁻¹` from the kept
//!   factorisation ([`Solver::solve_checked`]); a rejected closure with `χ² ≤ chi2` comes back, an
//!   accepted one above it is rejected, and the graph is solved again (at most [`ESTIMATE_ROUNDS`]).
//!
//! Rejected closures stay in the graph, marked ([`ClosureCheck`]). The experience map runs the same χ²
//! and pairwise test on each closure as it arrives, in its measured units ([`crate::arrival`]; off by
//! default).
use crate::graph::{Edge, PoseGraph};
use crate::params::SolverParams;
use crate::solve::{rejected_closures, SolveReport, Solver};
use crate::Progress;
use cogmap_core::Pose2;

pub(crate) type M3 = [[f64; 3]; 3];

/// Thresholds of the closure checks, χ² with 3 degrees of freedom.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CheckParams {
    /// A closure whose χ² against the odometry exceeds this is rejected at arrival (`0`: no arrival test).
    pub chi2: f64,
    /// Two closures are consistent when the χ² of the loop they form exceeds this for neither
    /// (`0`: no pairwise test).
    pub pair_chi2: f64,
}

/// χ² quantile 0.999 with 3 degrees of freedom.
pub const CHI2_3_999: f64 = 16.266;

impl Default for CheckParams {
    fn default() -> Self {
        CheckParams { chi2: CHI2_3_999, pair_chi2: CHI2_3_999 }
    }
}

/// The verdict of the closure checks, per edge of the graph.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct ClosureCheck {
    /// The edge is a loop closure.
    pub closure: Vec<bool>,
    /// Rejected by the arrival χ² test.
    pub by_chi2: Vec<bool>,
    /// Passed the arrival test but not in the largest mutually consistent set.
    pub by_pairs: Vec<bool>,
    /// Rejected by a test, then brought back by the solved estimate.
    pub readmitted: Vec<bool>,
    /// Passed both tests but rejected by its leave-one-out χ² against the solved estimate.
    pub by_estimate: Vec<bool>,
}

impl ClosureCheck {
    /// No edge rejected.
    fn none(graph: &PoseGraph) -> ClosureCheck {
        let n = graph.edges.len();
        ClosureCheck {
            closure: graph.loop_closures(),
            by_chi2: vec![false; n],
            by_pairs: vec![false; n],
            readmitted: vec![false; n],
            by_estimate: vec![false; n],
        }
    }

    /// Whether edge `k` is left out of the solve (rejected by a test and not brought back).
    pub fn excluded(&self, k: usize) -> bool {
        (self.by_chi2[k] || self.by_pairs[k]) && !self.readmitted[k] || self.by_estimate[k]
    }

    /// How many closures the arrival test and the pairwise test rejected, the solved estimate
    /// brought back, and the estimate rejected.
    pub fn counts(&self) -> [usize; 4] {
        let count = |v: &[bool]| v.iter().filter(|&&b| b).count();
        [count(&self.by_chi2), count(&self.by_pairs), count(&self.readmitted), count(&self.by_estimate)]
    }
}

/// Runs the arrival and pairwise tests on the loop closures of `graph` (at dead reckoning along its
/// odometry; the poses of `graph` are not read).
pub fn check_closures(graph: &PoseGraph, params: &CheckParams) -> ClosureCheck {
    let mut check = ClosureCheck::none(graph);
    if graph.validate().is_err() || (params.chi2 <= 0.0 && params.pair_chi2 <= 0.0) {
        return check;
    }
    let tree = Tree::new(graph, &check.closure);
    let model: Vec<ClosureModel> =
        (0..graph.edges.len()).filter(|&k| check.closure[k]).map(|k| ClosureModel::new(graph, &tree, k)).collect();
    let passed: Vec<usize> = (0..model.len())
        .filter(|&m| {
            let ok = params.chi2 <= 0.0 || model[m].chi2 <= params.chi2;
            check.by_chi2[model[m].edge] = !ok;
            ok
        })
        .collect();
    if params.pair_chi2 > 0.0 {
        let n = passed.len();
        let mut adjacency = vec![vec![0u64; n.div_ceil(64)]; n];
        for a in 0..n {
            for b in a + 1..n {
                if pair_chi2(&tree, &model[passed[a]], &model[passed[b]]) <= params.pair_chi2 {
                    adjacency[a][b / 64] |= 1 << (b % 64);
                    adjacency[b][a / 64] |= 1 << (a % 64);
                }
            }
        }
        let keep = max_clique(&adjacency);
        for (a, &m) in passed.iter().enumerate() {
            check.by_pairs[model[m].edge] = !keep.contains(&a);
        }
    }
    check
}

/// The odometry forest: parents, dead-reckoned poses, the covariance sums `C` and binary lifting
/// tables for the lowest common ancestor.
struct Tree {
    poses: Vec<Pose2>,
    component: Vec<usize>,
    depth: Vec<usize>,
    /// `up[l][v]`: the `2^l`-th ancestor of `v` (the root's is itself).
    up: Vec<Vec<usize>>,
    cov: Vec<M3>,
}

impl Tree {
    fn new(graph: &PoseGraph, closure: &[bool]) -> Tree {
        let n = graph.poses.len();
        let mut adjacent: Vec<Vec<usize>> = vec![Vec::new(); n];
        for (k, e) in graph.edges.iter().enumerate().filter(|(k, _)| !closure[*k]) {
            adjacent[e.from].push(k);
            adjacent[e.to].push(k);
        }
        let mut tree = Tree {
            poses: vec![Pose2::default(); n],
            component: vec![usize::MAX; n],
            depth: vec![0; n],
            up: vec![vec![0; n]],
            cov: vec![[[0.0; 3]; 3]; n],
        };
        let roots = std::iter::once(graph.fixed.min(n.saturating_sub(1))).chain(0..n);
        let mut queue = std::collections::VecDeque::new();
        for root in roots.take_while(|_| n > 0) {
            if tree.component[root] != usize::MAX {
                continue;
            }
            tree.component[root] = root;
            tree.up[0][root] = root;
            tree.poses[root] = graph.poses[root];
            queue.push_back(root);
            while let Some(u) = queue.pop_front() {
                for &k in &adjacent[u] {
                    let e = &graph.edges[k];
                    let v = if e.from == u { e.to } else { e.from };
                    if tree.component[v] != usize::MAX {
                        continue;
                    }
                    tree.component[v] = root;
                    tree.up[0][v] = u;
                    tree.depth[v] = tree.depth[u] + 1;
                    tree.poses[v] = if e.from == u {
                        tree.poses[u].compose(&e.delta)
                    } else {
                        tree.poses[u].compose(&e.delta.between(&Pose2::default()))
                    };
                    queue.push_back(v);
                }
            }
        }
        // the covariance sums, parents before children (BFS depth order)
        let mut order: Vec<usize> = (0..n).collect();
        order.sort_by_key(|&v| tree.depth[v]);
        let parent_edge = tree_parent_edges(graph, closure, &tree.up[0]);
        for &v in &order {
            if let Some(k) = parent_edge[v] {
                let e = &graph.edges[k];
                let g = mul(&m_inv(&tree.poses[e.to]), &b_rot(tree.poses[e.from].theta));
                let add = mul(&mul(&g, &inverse(&e.information)), &transpose(&g));
                let u = tree.up[0][v];
                tree.cov[v] = add3(&tree.cov[u], &add, 1.0);
            }
        }
        let levels = usize::BITS - n.max(1).leading_zeros();
        for l in 1..levels as usize {
            let prev = &tree.up[l - 1];
            let next: Vec<usize> = (0..n).map(|v| prev[prev[v]]).collect();
            tree.up.push(next);
        }
        tree
    }

    fn lca(&self, mut a: usize, mut b: usize) -> Option<usize> {
        if self.component[a] != self.component[b] {
            return None;
        }
        if self.depth[a] < self.depth[b] {
            std::mem::swap(&mut a, &mut b);
        }
        let diff = self.depth[a] - self.depth[b];
        for (l, up) in self.up.iter().enumerate() {
            if diff >> l & 1 == 1 {
                a = up[a];
            }
        }
        if a == b {
            return Some(a);
        }
        for up in self.up.iter().rev() {
            if up[a] != up[b] {
                a = up[a];
                b = up[b];
            }
        }
        Some(self.up[0][a])
    }

    /// `Cov(q_x, q_y)`.
    fn cov(&self, x: usize, y: usize) -> M3 {
        self.lca(x, y).map_or([[0.0; 3]; 3], |c| self.cov[c])
    }

    /// `Cov(q_j − q_i, q_b − q_a)`.
    fn path_cov(&self, (i, j): (usize, usize), (a, b): (usize, usize)) -> M3 {
        let s = add3(&self.cov(j, b), &self.cov(j, a), -1.0);
        let s = add3(&s, &self.cov(i, b), -1.0);
        add3(&s, &self.cov(i, a), 1.0)
    }
}

/// For every pose, the odometry edge to its parent in the forest (`None` for a root).
fn tree_parent_edges(graph: &PoseGraph, closure: &[bool], parent: &[usize]) -> Vec<Option<usize>> {
    let mut out = vec![None; parent.len()];
    for (k, e) in graph.edges.iter().enumerate().filter(|(k, _)| !closure[*k]) {
        if parent[e.to] == e.from && e.to != e.from && out[e.to].is_none() {
            out[e.to] = Some(k);
        } else if parent[e.from] == e.to && e.to != e.from && out[e.from].is_none() {
            out[e.from] = Some(k);
        }
    }
    out
}

/// A closure's linear model at dead reckoning.
struct ClosureModel {
    edge: usize,
    ends: (usize, usize),
    r: [f64; 3],
    k: M3,
    s: M3,
    chi2: f64,
}

impl ClosureModel {
    fn new(graph: &PoseGraph, tree: &Tree, edge: usize) -> ClosureModel {
        let e = &graph.edges[edge];
        let (r, (_, jj)) = e.linearize(&tree.poses[e.from], &tree.poses[e.to]);
        let k = mul(&jj, &m_of(&tree.poses[e.to]));
        let ends = (e.from, e.to);
        let s = add3(&mul(&mul(&k, &tree.path_cov(ends, ends)), &transpose(&k)), &inverse(&e.information), 1.0);
        let chi2 = chi2_3(&s, &r);
        ClosureModel { edge, ends, r, k, s, chi2 }
    }
}

/// The pairwise χ² of closures `a` and `b`: the larger of `χ²_ab − χ²_a` and `χ²_ab − χ²_b`.
fn pair_chi2(tree: &Tree, a: &ClosureModel, b: &ClosureModel) -> f64 {
    let cross = mul(&mul(&a.k, &tree.path_cov(a.ends, b.ends)), &transpose(&b.k));
    let mut s = [0.0; 36];
    for p in 0..3 {
        for q in 0..3 {
            s[p * 6 + q] = a.s[p][q];
            s[(p + 3) * 6 + q + 3] = b.s[p][q];
            s[p * 6 + q + 3] = cross[p][q];
            s[(q + 3) * 6 + p] = cross[p][q];
        }
    }
    let r = [a.r[0], a.r[1], a.r[2], b.r[0], b.r[1], b.r[2]];
    let joint = quadratic(&s, &r, 6);
    (joint - a.chi2).max(joint - b.chi2)
}

/// `rᵀ S⁻¹ r` for a 3×3 `S`.
pub(crate) fn chi2_3(s: &M3, r: &[f64; 3]) -> f64 {
    let flat = [s[0][0], s[0][1], s[0][2], s[1][0], s[1][1], s[1][2], s[2][0], s[2][1], s[2][2]];
    quadratic(&flat, r, 3)
}

/// The leave-one-out χ² of [`Solver::innovation_chi2`](crate::Solver): `P = J H⁻¹ Jᵀ`, the closure's
/// information `Ω` and IRLS weight `w` in `H`, its residual `r`.
pub(crate) fn leave_one_out_chi2(p: &M3, information: &M3, weight: f64, r: &[f64; 3]) -> f64 {
    let pw = mul(p, &information.map(|row| row.map(|v| v * weight)));
    let a = inverse(&add3(&IDENTITY, &pw, -1.0));
    let r_out = [0, 1, 2].map(|i| (0..3).map(|k| a[i][k] * r[k]).sum::<f64>());
    let s = add3(&inverse(information), &mul(&a, p), 1.0);
    chi2_3(&[0, 1, 2].map(|i| [0, 1, 2].map(|j| 0.5 * (s[i][j] + s[j][i]))), &r_out)
}

const IDENTITY: M3 = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];

/// `rᵀ S⁻¹ r` for the symmetric positive definite row-major `m × m` `S` (`m ≤ 6`), by Cholesky; `∞`
/// when `S` is not positive definite.
fn quadratic(s: &[f64], r: &[f64], m: usize) -> f64 {
    let mut l = [0.0; 36];
    let mut y = [0.0; 6];
    for i in 0..m {
        for j in 0..=i {
            let sum = s[i * m + j] - (0..j).map(|k| l[i * m + k] * l[j * m + k]).sum::<f64>();
            if i == j {
                if sum.is_nan() || sum <= 0.0 {
                    return f64::INFINITY;
                }
                l[i * m + i] = sum.sqrt();
            } else {
                l[i * m + j] = sum / l[j * m + j];
            }
        }
        y[i] = (r[i] - (0..i).map(|k| l[i * m + k] * y[k]).sum::<f64>()) / l[i * m + i];
    }
    y[..m].iter().map(|v| v * v).sum()
}

/// A large clique of the graph given by `adjacency` (bit rows): from each of the 64 (16 beyond 256
/// vertices) vertices of highest degree, grow a clique by adding the candidate with most neighbours among the remaining
/// candidates (ties: the lowest index); the largest wins (ties: the first). Deterministic; `O(n²)` a
/// start (the neighbour counts are kept up to date as candidates drop out).
pub(crate) fn max_clique(adjacency: &[Vec<u64>]) -> Vec<usize> {
    let n = adjacency.len();
    let has = |row: &[u64], v: usize| row[v / 64] >> (v % 64) & 1 == 1;
    let members = |row: &[u64]| (0..n).filter(move |&v| row[v / 64] >> (v % 64) & 1 == 1).collect::<Vec<_>>();
    let degree: Vec<u32> = adjacency.iter().map(|row| row.iter().map(|w| w.count_ones()).sum()).collect();
    let mut starts: Vec<usize> = (0..n).collect();
    starts.sort_by_key(|&v| (std::cmp::Reverse(degree[v]), v));
    let mut best: Vec<usize> = Vec::new();
    for &start in starts.iter().take(if n <= 256 { 64 } else { 16 }) {
        let mut clique = vec![start];
        let mut cand = adjacency[start].clone();
        let mut list = members(&cand);
        let mut count: Vec<u32> = vec![0; n];
        for &v in &list {
            count[v] = adjacency[v].iter().zip(&cand).map(|(a, b)| (a & b).count_ones()).sum();
        }
        while let Some(&v) = list.iter().max_by_key(|&&u| (count[u], std::cmp::Reverse(u))) {
            clique.push(v);
            list.retain(|&u| {
                if has(&adjacency[v], u) {
                    return true;
                }
                cand[u / 64] &= !(1 << (u % 64));
                for (word, bits) in adjacency[u].iter().enumerate() {
                    let mut b = *bits;
                    while b != 0 {
                        count[64 * word + b.trailing_zeros() as usize] =
                            count[64 * word + b.trailing_zeros() as usize].saturating_sub(1);
                        b &= b - 1;
                    }
                }
                false
            });
        }
        if clique.len() > best.len() {
            best = clique;
        }
    }
    best.sort_unstable();
    best
}

impl Solver {
    /// The robust solve with the closure checks first: the closures [`check_closures`] rejects are
    /// left out, the rest solved by [`solve_graduated`](Self::solve_graduated); then every closure is
    /// judged by its leave-one-out innovation χ² against the solution (threshold `check.chi2`, or
    /// [`CHI2_3_999`] without an arrival test): a rejected one it agrees with comes back, an accepted
    /// one it disagrees with is left out, and the graph is solved again from there, until nothing
    /// changes or after [`ESTIMATE_ROUNDS`] re-solves. Returns the summed report (its
    /// `rejected_closures` counts the closures left out and those the kernel rejects) and the marks.
    pub fn solve_checked(
        &mut self,
        graph: &mut PoseGraph,
        params: &SolverParams,
        check_params: &CheckParams,
        observer: &mut dyn FnMut(&Progress),
    ) -> (SolveReport, ClosureCheck) {
        let mut check = check_closures(graph, check_params);
        let mut report = self.solve_without(graph, params, &check, observer);
        let limit = if check_params.chi2 > 0.0 { check_params.chi2 } else { CHI2_3_999 };
        let closures: Vec<usize> = (0..graph.edges.len()).filter(|&k| check.closure[k]).collect();
        for _ in 0..ESTIMATE_ROUNDS {
            let candidates: Vec<(Edge, bool)> =
                closures.iter().map(|&k| (graph.edges[k], !check.excluded(k))).collect();
            let Some(chi2) = self.innovation_chi2(&kept_graph(graph, &check), params, &candidates) else { break };
            let mut changed = false;
            for (&k, &c) in closures.iter().zip(&chi2) {
                let tested = check.by_chi2[k] || check.by_pairs[k];
                let (back, out) = (tested && c <= limit, !tested && c > limit);
                changed |= back != check.readmitted[k] || out != check.by_estimate[k];
                check.readmitted[k] = back;
                check.by_estimate[k] = out;
            }
            if !changed {
                break;
            }
            let initial = report.initial_cost;
            let again = self.solve_without(graph, params, &check, observer);
            report = SolveReport {
                iterations: report.iterations + again.iterations,
                factorizations: report.factorizations + again.factorizations,
                accepted: report.accepted + again.accepted,
                seconds: report.seconds + again.seconds,
                symbolic_seconds: report.symbolic_seconds + again.symbolic_seconds,
                factor_seconds: report.factor_seconds + again.factor_seconds,
                initial_cost: initial,
                ..again
            };
        }
        report.rejected_closures = rejected(graph, params, &check).iter().filter(|&&r| r).count();
        (report, check)
    }

    /// Solves `graph` without the closures `check` excludes (they stay in `graph`).
    fn solve_without(
        &mut self,
        graph: &mut PoseGraph,
        params: &SolverParams,
        check: &ClosureCheck,
        observer: &mut dyn FnMut(&Progress),
    ) -> SolveReport {
        let mut kept = kept_graph(graph, check);
        let r = self.solve_graduated(&mut kept, params, observer);
        graph.poses = kept.poses;
        r
    }
}

/// `graph` without the closures `check` excludes.
fn kept_graph(graph: &PoseGraph, check: &ClosureCheck) -> PoseGraph {
    PoseGraph {
        poses: graph.poses.clone(),
        ids: Vec::new(),
        edges: graph.edges.iter().enumerate().filter(|(k, _)| !check.excluded(*k)).map(|(_, e)| *e).collect(),
        fixed: graph.fixed,
    }
}

/// Solves `graph` by plain least squares from its poses and returns the χ² of each of `candidates`
/// (closures not in `graph`) against the solution, `rᵀ (J H⁻¹ Jᵀ + Ω⁻¹)⁻¹ r` ([`Solver::solve_checked`]'s
/// readmission test); `None` when the solve left no factorisation.
pub fn chi2_against_solution(graph: &mut PoseGraph, params: &SolverParams, candidates: &[Edge]) -> Option<Vec<f64>> {
    let mut solver = Solver::new();
    let plain = SolverParams { loss: crate::Loss::Trivial, dcs_phi: 0.0, ..*params };
    solver.solve(graph, &plain);
    let c: Vec<(Edge, bool)> = candidates.iter().map(|e| (*e, false)).collect();
    solver.innovation_chi2(graph, &plain, &c)
}

/// Most re-solves of [`Solver::solve_checked`] after the first, each after the estimate changed its
/// verdict on some closure.
pub const ESTIMATE_ROUNDS: usize = 3;

/// The closures rejected in the end: left out by the checks, or rejected by the robust kernel of
/// `params` ([`rejected_closures`]) at the current poses.
pub fn rejected(graph: &PoseGraph, params: &SolverParams, check: &ClosureCheck) -> Vec<bool> {
    let kernel = rejected_closures(graph, params);
    (0..graph.edges.len()).map(|k| kernel[k] || (k < check.by_chi2.len() && check.excluded(k))).collect()
}

pub(crate) fn mul(a: &M3, b: &M3) -> M3 {
    let mut r = [[0.0; 3]; 3];
    for (i, row) in r.iter_mut().enumerate() {
        for (j, v) in row.iter_mut().enumerate() {
            *v = (0..3).map(|k| a[i][k] * b[k][j]).sum();
        }
    }
    r
}

/// `a v`.
pub(crate) fn mat_vec(a: &M3, v: &[f64; 3]) -> [f64; 3] {
    let row = |r: &[f64; 3]| r[0] * v[0] + r[1] * v[1] + r[2] * v[2];
    [row(&a[0]), row(&a[1]), row(&a[2])]
}

pub(crate) fn transpose(a: &M3) -> M3 {
    [0, 1, 2].map(|i| [0, 1, 2].map(|j| a[j][i]))
}

pub(crate) fn add3(a: &M3, b: &M3, sign: f64) -> M3 {
    [0, 1, 2].map(|i| [0, 1, 2].map(|j| a[i][j] + sign * b[i][j]))
}

pub(crate) fn m_of(p: &Pose2) -> M3 {
    [[1.0, 0.0, -p.y], [0.0, 1.0, p.x], [0.0, 0.0, 1.0]]
}

pub(crate) fn m_inv(p: &Pose2) -> M3 {
    [[1.0, 0.0, p.y], [0.0, 1.0, -p.x], [0.0, 0.0, 1.0]]
}

pub(crate) fn b_rot(theta: f64) -> M3 {
    let (s, c) = theta.sin_cos();
    [[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]]
}

/// The inverse of a 3×3 information matrix (the covariance); a singular one gets a tiny ridge first.
pub(crate) fn inverse(a: &M3) -> M3 {
    let det = |m: &M3| {
        m[0][0] * (m[1][1] * m[2][2] - m[1][2] * m[2][1]) - m[0][1] * (m[1][0] * m[2][2] - m[1][2] * m[2][0])
            + m[0][2] * (m[1][0] * m[2][1] - m[1][1] * m[2][0])
    };
    let mut m = *a;
    let scale = (m[0][0].abs() + m[1][1].abs() + m[2][2].abs()).max(1e-300);
    if det(&m).abs() <= 1e-12 * scale.powi(3) {
        for (i, row) in m.iter_mut().enumerate() {
            row[i] += 1e-6 * scale;
        }
    }
    let d = det(&m);
    let c = |i: usize, j: usize| {
        let (r0, r1) = ((i + 1) % 3, (i + 2) % 3);
        let (c0, c1) = ((j + 1) % 3, (j + 2) % 3);
        m[r0][c0] * m[r1][c1] - m[r0][c1] * m[r1][c0]
    };
    [0, 1, 2].map(|i| [0, 1, 2].map(|j| c(j, i) / d))
}
