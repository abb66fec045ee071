//! [`PoseGraph`]: experiences as SE(2) poses and links as relative-pose constraints, the form both back
//! ends and the g2o files work on.
use crate::error::MapError;
use crate::params::Loss;
use cogmap_core::{angle, Pose2};

/// A relative-pose constraint `e_ij` from pose `from` to pose `to`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Edge {
    /// Index (into [`PoseGraph::poses`]) of the pose the constraint starts at, `i`.
    pub from: usize,
    /// Index of the pose it ends at, `j`.
    pub to: usize,
    /// The measured displacement in the frame of `from` (`x, y` = `d·(cos h, sin h)`, metres) and the
    /// heading change (`θ` = OpenRatSLAM's `facing_rad`, radians).
    pub delta: Pose2,
    /// Information matrix `Ω` (symmetric, positive semi-definite) of the residual, in the frame of
    /// `from` (g2o's and Ceres' convention): `rᵀ Ω r` is the whitened squared error, χ²-distributed with
    /// 3 degrees of freedom when `Ω` is the measurement's inverse covariance.
    pub information: [[f64; 3]; 3],
    /// A loop closure of one revisit measured through the revisit's offset vertex ([`Offset`]): the
    /// constraint ends at `e_j ⊕ o` instead of `e_j`. `None` for every other edge.
    pub offset: Option<Offset>,
}

/// The per-revisit offset unknown of a loop closure (the map's `closure_revisit_offset`): a vertex of the
/// graph, shared by every closure of one revisit, that holds `o = (along, across, θ)` — where the robot
/// stands relative to the matched experience, in that experience's frame — so the closure's residual is
/// measured from `e_j ⊕ o`,
///
/// ```text
/// q = e_j ⊕ o = (t_j + R(θ_j)·t_o, θ_j + θ_o),   r = [R(θ_i)ᵀ (t_q − t_i) − (δx, δy), wrap(θ_q − θ_i − δθ)]
/// ```
///
/// and the edge that starts the revisit carries the offset's prior `½ Σ_a prior_a·o_a²` (zero
/// `prior` on the others). With the offset marginalised, the `N` closures of one revisit have the
/// covariance `σ_i²·I + σ_c²·11ᵀ` per axis (`σ_i` each closure's own, `σ_c² = 1/prior` the revisit's
/// common one), which is what the offset vertex models exactly.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Offset {
    /// Index (into [`PoseGraph::poses`]) of the offset vertex; its pose is `o`, not a world pose.
    pub vertex: usize,
    /// Diagonal information of the offset's prior `o ~ N(0, diag(1/prior))` (along, across, heading),
    /// counted once per revisit: on its first closure, zero on the others.
    pub prior: [f64; 3],
}

/// The 3×3 Jacobians `(∂r/∂e_i, ∂r/∂e_j)` of [`Edge::residual`].
pub(crate) type Jacobians = ([[f64; 3]; 3], [[f64; 3]; 3]);

/// `e_j ⊕ o` ([`Offset`]) and the Jacobians `(∂q/∂e_j, ∂q/∂o)`:
///
/// ```text
/// ∂q/∂e_j = [[1, 0, −s·o_x − c·o_y], [0, 1, c·o_x − s·o_y], [0, 0, 1]],   ∂q/∂o = [[c, −s, 0], [s, c, 0], [0, 0, 1]]
/// ```
///
/// (`c, s` of `θ_j`).
pub(crate) fn through_offset(pj: &Pose2, po: &Pose2) -> (Pose2, Jacobians) {
    let (s, c) = pj.theta.sin_cos();
    let q = Pose2 { x: pj.x + c * po.x - s * po.y, y: pj.y + s * po.x + c * po.y, theta: pj.theta + po.theta };
    let qj = [[1.0, 0.0, -s * po.x - c * po.y], [0.0, 1.0, c * po.x - s * po.y], [0.0, 0.0, 1.0]];
    let qo = [[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]];
    (q, (qj, qo))
}

fn mul3(a: &[[f64; 3]; 3], b: &[[f64; 3]; 3]) -> [[f64; 3]; 3] {
    let mut r = [[0.0; 3]; 3];
    for (i, row) in r.iter_mut().enumerate() {
        for (j, v) in row.iter_mut().enumerate() {
            *v = (0..3).map(|k| a[i][k] * b[k][j]).sum();
        }
    }
    r
}

impl Edge {
    /// The residual of Eq. (9) of Zeng et al. in the standard SE(2) form: the pose of `j` seen from
    /// `i`, minus the measurement, angle wrapped,
    ///
    /// ```text
    /// r = [ R(θ_i)ᵀ (t_j − t_i) − (δx, δy),  wrap(θ_j − θ_i − δθ) ]
    /// ```
    ///
    /// with `(δx, δy) = d·(cos h, sin h)` and `δθ` = OpenRatSLAM's `facing_rad`. Its norm is the
    /// paper's world-frame residual's (a rotation of it); the frame matters for an anisotropic `Ω`.
    pub fn residual(&self, pi: &Pose2, pj: &Pose2) -> [f64; 3] {
        let (s, c) = pi.theta.sin_cos();
        let (dx, dy) = (pj.x - pi.x, pj.y - pi.y);
        let dth = pj.theta - pi.theta - self.delta.theta;
        [c * dx + s * dy - self.delta.x, -s * dx + c * dy - self.delta.y, wrap_pi_lazily(dth)]
    }

    /// [`residual`](Self::residual) and its analytic Jacobians, from one `sin_cos`:
    ///
    /// ```text
    /// ∂r/∂e_i = [[−c, −s, −s·Δx + c·Δy], [s, −c, −c·Δx − s·Δy], [0, 0, −1]]
    /// ∂r/∂e_j = [[ c,  s, 0], [−s, c, 0], [0, 0, 1]]
    /// ```
    ///
    /// (`c, s` of `θ_i`, `Δ = t_j − t_i`). A self-loop (`from == to`) gets their sum in both.
    pub(crate) fn linearize(&self, pi: &Pose2, pj: &Pose2) -> ([f64; 3], Jacobians) {
        let (s, c) = pi.theta.sin_cos();
        let (dx, dy) = (pj.x - pi.x, pj.y - pi.y);
        let dth = pj.theta - pi.theta - self.delta.theta;
        let r = [c * dx + s * dy - self.delta.x, -s * dx + c * dy - self.delta.y, wrap_pi_lazily(dth)];
        let mut ji = [[-c, -s, -s * dx + c * dy], [s, -c, -c * dx - s * dy], [0.0, 0.0, -1.0]];
        let mut jj = [[c, s, 0.0], [-s, c, 0.0], [0.0, 0.0, 1.0]];
        if self.from == self.to {
            for (row_i, row_j) in ji.iter_mut().zip(&jj) {
                for (v, w) in row_i.iter_mut().zip(row_j) {
                    *v += w;
                }
            }
            jj = ji;
        }
        (r, (ji, jj))
    }

    /// [`residual`](Self::residual) at `poses`: from `poses[from]` to `poses[to]`, or to
    /// `poses[to] ⊕ poses[o]` for an edge measured through a revisit's [`Offset`].
    pub fn residual_at(&self, poses: &[Pose2]) -> [f64; 3] {
        match self.offset {
            None => self.residual(&poses[self.from], &poses[self.to]),
            Some(o) => self.residual(&poses[self.from], &through_offset(&poses[self.to], &poses[o.vertex]).0),
        }
    }

    /// [`linearize`](Self::linearize) at `poses`, with `∂r/∂o` for an edge through an [`Offset`]
    /// (the chain rule through [`through_offset`]: `∂r/∂e_j = J_q·∂q/∂e_j`, `∂r/∂o = J_q·∂q/∂o`).
    pub(crate) fn linearize_at(&self, poses: &[Pose2]) -> ([f64; 3], Jacobians, Option<[[f64; 3]; 3]>) {
        match self.offset {
            None => {
                let (r, j) = self.linearize(&poses[self.from], &poses[self.to]);
                (r, j, None)
            }
            Some(o) => {
                let (q, (qj, qo)) = through_offset(&poses[self.to], &poses[o.vertex]);
                let (r, (ji, jq)) = self.linearize(&poses[self.from], &q);
                (r, (ji, mul3(&jq, &qj)), Some(mul3(&jq, &qo)))
            }
        }
    }

    /// The offset prior's cost term `Σ_a prior_a·o_a²` at `poses` (0 without an [`Offset`]): added to
    /// the edge's `ρ(s)` outside the robust kernel.
    pub fn prior_term(&self, poses: &[Pose2]) -> f64 {
        self.offset.map_or(0.0, |o| {
            let p = &poses[o.vertex];
            o.prior[0] * p.x * p.x + o.prior[1] * p.y * p.y + o.prior[2] * p.theta * p.theta
        })
    }

    /// The squared weighted residual norm `s = fᵀ Ω f`.
    pub fn squared_norm(&self, f: &[f64; 3]) -> f64 {
        let o = &self.information;
        let mut s = 0.0;
        for a in 0..3 {
            for b in 0..3 {
                s += f[a] * o[a][b] * f[b];
            }
        }
        s
    }
}

/// A planar pose graph: the standalone problem the solver works on, without the experience map.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct PoseGraph {
    /// Vertex poses, world frame.
    pub poses: Vec<Pose2>,
    /// Vertex ids as written to g2o (`ids[k]` is the id of `poses[k]`); empty means `0, 1, 2, …`.
    pub ids: Vec<u32>,
    /// Constraints.
    pub edges: Vec<Edge>,
    /// Index of the pose held fixed (the gauge); `0` by default, set by g2o's `FIX`.
    pub fixed: usize,
}

impl PoseGraph {
    /// The id of pose `k` (its g2o vertex id).
    pub fn id(&self, k: usize) -> u32 {
        self.ids.get(k).copied().unwrap_or(k as u32)
    }

    /// A graph from vertices `(id, pose)` and constraints `(from id, to id, delta)` (e.g. the nodes and
    /// edges of a `TopologicalMap`, whose edge transform is `delta` in the from-frame), every constraint
    /// with `information`. Poses are ordered by id; the lowest id is fixed.
    ///
    /// # Errors
    /// [`MapError::Graph`] for a duplicate vertex id or an edge naming a missing vertex.
    pub fn from_vertices_and_edges(
        vertices: impl IntoIterator<Item = (u32, Pose2)>,
        edges: impl IntoIterator<Item = (u32, u32, Pose2)>,
        information: [[f64; 3]; 3],
    ) -> Result<PoseGraph, MapError> {
        let mut v: Vec<(u32, Pose2)> = vertices.into_iter().collect();
        v.sort_by_key(|p| p.0);
        if let Some(w) = v.windows(2).find(|w| w[0].0 == w[1].0) {
            return Err(MapError::Graph(format!("vertex {} appears twice", w[0].0)));
        }
        let index = |id: u32| {
            v.binary_search_by_key(&id, |p| p.0)
                .map_err(|_| MapError::Graph(format!("an edge names vertex {id}, which is not in the graph")))
        };
        let edges = edges
            .into_iter()
            .map(|(a, b, delta)| Ok(Edge { from: index(a)?, to: index(b)?, delta, information, offset: None }))
            .collect::<Result<Vec<_>, MapError>>()?;
        let graph =
            PoseGraph { ids: v.iter().map(|p| p.0).collect(), poses: v.iter().map(|p| p.1).collect(), edges, fixed: 0 };
        graph.validate()?;
        Ok(graph)
    }

    /// Writes the poses as CSV: a header `id,x,y,theta`, then one line per pose.
    ///
    /// # Errors
    /// The writer's I/O error.
    pub fn write_csv(&self, mut w: impl std::io::Write) -> std::io::Result<()> {
        writeln!(w, "id,x,y,theta")?;
        for (k, p) in self.poses.iter().enumerate() {
            writeln!(w, "{},{},{},{}", self.id(k), p.x, p.y, p.theta)?;
        }
        Ok(())
    }

    /// Checks that every edge names existing poses and every number is finite.
    ///
    /// # Errors
    /// [`MapError::Graph`] naming the edge or pose.
    pub fn validate(&self) -> Result<(), MapError> {
        let n = self.poses.len();
        if !self.ids.is_empty() && self.ids.len() != n {
            return Err(MapError::Graph(format!("{} ids for {} poses", self.ids.len(), n)));
        }
        if n > 0 && self.fixed >= n {
            return Err(MapError::Graph(format!("fixed pose {} of {}", self.fixed, n)));
        }
        for (k, p) in self.poses.iter().enumerate() {
            if !(p.x.is_finite() && p.y.is_finite() && p.theta.is_finite()) {
                return Err(MapError::Graph(format!("pose {} is not finite: {p:?}", self.id(k))));
            }
        }
        for (k, e) in self.edges.iter().enumerate() {
            if e.from >= n || e.to >= n {
                return Err(MapError::Graph(format!(
                    "edge {k} joins {} and {}, but there are {n} poses",
                    e.from, e.to
                )));
            }
            if let Some(o) = e.offset.filter(|o| o.vertex >= n || o.vertex == e.to || o.vertex == e.from) {
                return Err(MapError::Graph(format!(
                    "edge {k} ({} → {}) is measured through offset vertex {}, which is not another of the {n} poses",
                    e.from, e.to, o.vertex
                )));
            }
            let finite = [e.delta.x, e.delta.y, e.delta.theta].iter().all(|v| v.is_finite())
                && e.information.iter().flatten().all(|v| v.is_finite())
                && e.offset.is_none_or(|o| o.prior.iter().all(|v| v.is_finite() && *v >= 0.0));
            if !finite {
                return Err(MapError::Graph(format!("edge {k} ({} → {}) has a non-finite value", e.from, e.to)));
            }
        }
        Ok(())
    }

    /// Which edges are loop closures: `true` for every edge that closes a cycle of the edges before it
    /// (Kruskal's rule over the edges in their order), `false` for the spanning forest of the first
    /// arrivals, i.e. odometry. For an experience map's graph this is exactly [`Link::loop_closure`]
    /// (a `CREATE_NODE` link reaches a new experience; a `CREATE_EDGE` link joins two it already has);
    /// for a g2o file whose odometry edges come first it is the usual split.
    ///
    /// [`Link::loop_closure`]: crate::Link::loop_closure
    pub fn loop_closures(&self) -> Vec<bool> {
        loop_closures(self.poses.len(), &self.edges)
    }

    /// The objective of Eq. (8) of Zeng et al., `½ Σ ρ(‖f_ij‖²_Ω)`, at the current poses.
    pub fn cost(&self, loss: Loss) -> f64 {
        cost_of(&self.poses, &self.edges, loss)
    }

    /// Position RMSE against `truth` (same length) after the least-squares SE(2) alignment of the
    /// positions (Umeyama without scale); metres.
    pub fn aligned_rmse(&self, truth: &[Pose2]) -> f64 {
        aligned_rmse(&self.poses, truth)
    }
}

/// [`angle::wrap_pi`], skipped (it is an fmod) for an angle already inside `(−π, π)`: the solver wraps
/// every edge's and pose's angle in every iteration.
pub(crate) fn wrap_pi_lazily(a: f64) -> f64 {
    if a.abs() < std::f64::consts::PI {
        a
    } else {
        angle::wrap_pi(a)
    }
}

/// [`PoseGraph::loop_closures`] of `edges` over `n` poses (edge ends `< n`).
pub(crate) fn loop_closures(n: usize, edges: &[Edge]) -> Vec<bool> {
    let mut parent: Vec<usize> = (0..n).collect();
    fn root(parent: &mut [usize], mut k: usize) -> usize {
        while parent[k] != k {
            parent[k] = parent[parent[k]];
            k = parent[k];
        }
        k
    }
    edges
        .iter()
        .map(|e| {
            if e.from >= n || e.to >= n {
                return false;
            }
            let (a, b) = (root(&mut parent, e.from), root(&mut parent, e.to));
            parent[a.max(b)] = a.min(b);
            a == b
        })
        .collect()
}

/// `½ Σ ρ(fᵀΩf)` over `edges` at `poses`.
pub(crate) fn cost_of(poses: &[Pose2], edges: &[Edge], loss: Loss) -> f64 {
    0.5 * edges
        .iter()
        .map(|e| {
            let f = e.residual_at(poses);
            loss.eval(e.squared_norm(&f)).0 + e.prior_term(poses)
        })
        .sum::<f64>()
}

/// Position RMSE of `est` against `truth` after the best rigid SE(2) alignment of `est` onto `truth`.
pub fn aligned_rmse(est: &[Pose2], truth: &[Pose2]) -> f64 {
    let n = est.len().min(truth.len());
    if n == 0 {
        return 0.0;
    }
    let nf = n as f64;
    let (mut ex, mut ey, mut tx, mut ty) = (0.0, 0.0, 0.0, 0.0);
    for k in 0..n {
        ex += est[k].x;
        ey += est[k].y;
        tx += truth[k].x;
        ty += truth[k].y;
    }
    let (ex, ey, tx, ty) = (ex / nf, ey / nf, tx / nf, ty / nf);
    // rotation maximising Σ (R a)·b: atan2(Σ a×b, Σ a·b)
    let (mut sc, mut ss) = (0.0, 0.0);
    for k in 0..n {
        let (ax, ay) = (est[k].x - ex, est[k].y - ey);
        let (bx, by) = (truth[k].x - tx, truth[k].y - ty);
        sc += ax * bx + ay * by;
        ss += ax * by - ay * bx;
    }
    let (s, c) = ss.atan2(sc).sin_cos();
    let mut sum = 0.0;
    for k in 0..n {
        let (ax, ay) = (est[k].x - ex, est[k].y - ey);
        let dx = c * ax - s * ay - (truth[k].x - tx);
        let dy = s * ax + c * ay - (truth[k].y - ty);
        sum += dx * dx + dy * dy;
    }
    (sum / nf).sqrt()
}

/// OpenRatSLAM's graph relaxation (`ExperienceMap::iterate`): `loops` passes; each pass visits the
/// experiences in id order and, for each, its outgoing links in creation order, and moves both ends
/// towards agreement:
///
/// ```text
/// l       = p_from + d·(cos(θ_from + h), sin(θ_from + h))
/// p_from += (p_to − l)·c,   p_to −= (p_to − l)·c
/// δθ      = signed_delta(θ_from + facing, θ_to)
/// θ_from  = wrap(θ_from + δθ·c),   θ_to = wrap(θ_to − δθ·c)
/// ```
///
/// with `c = correction` (`exp_correction`). No pose is held fixed, as in OpenRatSLAM.
pub fn relax(graph: &mut PoseGraph, loops: usize, correction: f64) {
    let mut order: Vec<usize> = (0..graph.edges.len()).collect();
    order.sort_by_key(|&k| graph.edges[k].from); // stable: creation order within one experience
    relax_in_order(&mut graph.poses, &graph.edges, &order, loops, correction);
}

pub(crate) fn relax_in_order(poses: &mut [Pose2], edges: &[Edge], order: &[usize], loops: usize, c: f64) {
    for _ in 0..loops {
        for &k in order {
            let e = &edges[k];
            let from = poses[e.from];
            let (s, co) = from.theta.sin_cos();
            let lx = from.x + co * e.delta.x - s * e.delta.y;
            let ly = from.y + s * e.delta.x + co * e.delta.y;
            let to = poses[e.to];
            let (dx, dy) = ((to.x - lx) * c, (to.y - ly) * c);
            poses[e.from].x += dx;
            poses[e.from].y += dy;
            poses[e.to].x -= dx;
            poses[e.to].y -= dy;
            let from_th = poses[e.from].theta;
            let to_th = poses[e.to].theta;
            let df = angle::signed_delta(from_th + e.delta.theta, to_th);
            poses[e.from].theta = angle::wrap_pi(from_th + df * c);
            poses[e.to].theta = angle::wrap_pi(poses[e.to].theta - df * c);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn residual_is_zero_for_a_consistent_pair() {
        let pi = Pose2::new(1.0, 2.0, 0.5);
        let (s, c) = 0.5f64.sin_cos();
        // move 0.3 forward and 0.1 left in i's frame, turn by 0.2
        let pj = Pose2::new(1.0 + 0.3 * c - 0.1 * s, 2.0 + 0.3 * s + 0.1 * c, 0.7);
        let e =
            Edge { from: 0, to: 1, delta: Pose2::new(0.3, 0.1, 0.2), information: [[1.0, 0.0, 0.0]; 3], offset: None };
        let f = e.residual(&pi, &pj);
        assert!(f.iter().all(|v| v.abs() < 1e-12), "{f:?}");
    }

    #[test]
    fn jacobians_match_finite_differences() {
        let e =
            Edge { from: 0, to: 1, delta: Pose2::new(0.4, -0.2, 0.3), information: [[1.0, 0.0, 0.0]; 3], offset: None };
        for (pi, pj) in [
            (Pose2::new(1.0, 2.0, 0.5), Pose2::new(1.7, 2.4, 1.1)),
            (Pose2::new(-3.0, 0.2, -2.9), Pose2::new(-2.1, -1.0, 2.8)),
            (Pose2::new(0.0, 0.0, 3.0), Pose2::new(0.1, 0.0, -3.0)),
        ] {
            let (r0, (ji, jj)) = e.linearize(&pi, &pj);
            assert_eq!(r0, e.residual(&pi, &pj));
            let h = 1e-6;
            for c in 0..3 {
                let bump = |p: &Pose2, s: f64| {
                    let mut q = *p;
                    match c {
                        0 => q.x += s,
                        1 => q.y += s,
                        _ => q.theta += s,
                    }
                    q
                };
                for (which, j) in [(0, &ji), (1, &jj)] {
                    let (rp, rm) = if which == 0 {
                        (e.residual(&bump(&pi, h), &pj), e.residual(&bump(&pi, -h), &pj))
                    } else {
                        (e.residual(&pi, &bump(&pj, h)), e.residual(&pi, &bump(&pj, -h)))
                    };
                    for a in 0..3 {
                        let fd = angle::signed_delta(rm[a], rp[a]) / (2.0 * h);
                        assert!((fd - j[a][c]).abs() < 1e-6, "J{which}[{a}][{c}] = {} vs {fd}", j[a][c]);
                    }
                }
            }
        }
    }

    #[test]
    fn jacobians_through_an_offset_match_finite_differences() {
        let o = Offset { vertex: 2, prior: [1.0; 3] };
        let e = Edge {
            from: 0,
            to: 1,
            delta: Pose2::new(0.4, -0.2, 0.3),
            information: [[1.0, 0.0, 0.0]; 3],
            offset: Some(o),
        };
        let poses = [Pose2::new(1.0, 2.0, 0.5), Pose2::new(1.7, 2.4, 2.9), Pose2::new(0.03, -0.02, 0.4)];
        let (r0, (ji, jj), jo) = e.linearize_at(&poses);
        let jo = jo.expect("∂r/∂o");
        assert_eq!(r0, e.residual_at(&poses));
        let h = 1e-6;
        for (k, j) in [(0, ji), (1, jj), (2, jo)] {
            #[allow(clippy::needless_range_loop)] // c picks the coordinate to bump and J's column
            for c in 0..3 {
                let bump = |s: f64| {
                    let mut p = poses;
                    match c {
                        0 => p[k].x += s,
                        1 => p[k].y += s,
                        _ => p[k].theta += s,
                    }
                    e.residual_at(&p)
                };
                let (rp, rm) = (bump(h), bump(-h));
                for a in 0..3 {
                    let fd = angle::signed_delta(rm[a], rp[a]) / (2.0 * h);
                    assert!((fd - j[a][c]).abs() < 1e-6, "vertex {k}: J[{a}][{c}] = {} vs {fd}", j[a][c]);
                }
            }
        }
    }

    #[test]
    fn residual_is_in_the_from_frame() {
        // j is 1 m ahead of i, i facing north: the residual of a "1 m ahead" measurement is zero, of
        // "1 m to the left" is (1, −1) in i's frame
        let pi = Pose2::new(0.0, 0.0, std::f64::consts::FRAC_PI_2);
        let pj = Pose2::new(0.0, 1.0, std::f64::consts::FRAC_PI_2);
        let ahead = Edge { from: 0, to: 1, delta: Pose2::new(1.0, 0.0, 0.0), information: [[0.0; 3]; 3], offset: None };
        assert!(ahead.residual(&pi, &pj).iter().all(|v| v.abs() < 1e-12));
        let left = Edge { delta: Pose2::new(0.0, 1.0, 0.0), ..ahead };
        let r = left.residual(&pi, &pj);
        assert!((r[0] - 1.0).abs() < 1e-12 && (r[1] + 1.0).abs() < 1e-12 && r[2].abs() < 1e-12, "{r:?}");
    }

    #[test]
    fn relaxation_satisfies_a_single_link_in_one_step() {
        let mut g = PoseGraph {
            poses: vec![Pose2::new(0.0, 0.0, 0.0), Pose2::new(2.0, 0.0, 0.4)],
            edges: vec![Edge {
                from: 0,
                to: 1,
                delta: Pose2::new(1.0, 0.0, 0.0),
                information: [[0.0; 3]; 3],
                offset: None,
            }],
            ..Default::default()
        };
        relax(&mut g, 1, 0.5);
        // both ends move half the 1 m error and half the 0.4 rad error
        assert!((g.poses[0].x - 0.5).abs() < 1e-12 && (g.poses[1].x - 1.5).abs() < 1e-12);
        assert!((g.poses[0].theta - 0.2).abs() < 1e-12 && (g.poses[1].theta - 0.2).abs() < 1e-12);
    }

    #[test]
    fn aligned_rmse_ignores_a_rigid_motion() {
        let truth: Vec<Pose2> = (0..5).map(|k| Pose2::new(k as f64, (k * k) as f64 * 0.1, 0.0)).collect();
        let (s, c) = 1.0f64.sin_cos();
        let est: Vec<Pose2> =
            truth.iter().map(|p| Pose2::new(c * p.x - s * p.y + 3.0, s * p.x + c * p.y - 1.0, 0.0)).collect();
        assert!(aligned_rmse(&est, &truth) < 1e-12);
    }
}
