//! The experience map's arrival test of a loop closure (the [`consistency`](crate::consistency) χ² in
//! the map's measured units): every new closure is judged against the current map before it may move
//! it; a rejected one stays in the map, marked, and comes back when later evidence supports it. Off by
//! default ([`Params::closure_check_chi2`] `= 0`; measured below).
//!
//! **Units.** With [`closure_keeps_odometry`](cogmap_core::OdometryParams::closure_keeps_odometry) every
//! link's information is the measured σ in the map's units: an odometry link's `diag(w_xy, w_xy, w_θ)`
//! stands for `σ_link,xy = link_sigma_xy_m`, `σ_link,θ = link_sigma_theta_rad`, and a closure's
//! [`Params::closure_information`] is that scaled by `(σ_link/σ_closure)²` per axis. So
//! `Σ_e = (D Ω_e D)⁻¹`, `D = diag(√s_xy, √s_xy, √s_θ)` from [`Params::whitening`], is each link's
//! measured covariance (m², rad²) and the χ² below is in whitened units.
//!
//! **The test.** A closure `c` from `i` (the experience the odometry counts from) to `j` (the matched
//! one) has the residual `r = r_c(e_i, e_j)` of Eq. (9) at the current poses. The map's estimate of
//! the pose of `j` relative to `i` is at least as exact as what any one path of taken links between them
//! gives alone, so the innovation covariance is bounded by the path's (first order, the perturbation
//! carried to the origin as in [`consistency`](crate::consistency): `δp_k = M(p_k) q_k`, each link
//! adding `±G_e n_e` with `G_e = M(p_to)⁻¹ B(θ_from)`), plus a yaw-rate bias `δb` the calibration has not
//! taken out, shared by every link of the path
//! ([`closure_check_yaw_rate_sigma_rad_s`](Params::closure_check_yaw_rate_sigma_rad_s) `= σ_b`):
//!
//! ```text
//! V = Σ_{e ∈ path(i, j)} G_e Σ_e G_eᵀ + σ_b² u uᵀ,   u = Σ_e ±G_e (0, 0, Δt_e)ᵀ,
//! K = ∂r/∂e_j · M(p_j),   S = K V Kᵀ + Σ_c,   χ² = rᵀ S⁻¹ r
//! ```
//!
//! The path is the one of least `Σ_e,xx + Σ_e,yy + L²·Σ_e,θθ` ([`LEVER_ARM_M`] `= L`) over the odometry
//! links and the closures taken so far (Dijkstra from `i`, stopped at `j`). `χ² > `
//! [`Params::closure_check_chi2`] (3 degrees of freedom) rejects the closure: it stays in the map,
//! marked [`Link::rejected`], with no weight in the optimisation, so the map does not move.
//!
//! **Coming back.** After every optimisation that took a new closure, the rejected ones are tested
//! again against the new estimate. And a closure rejected on arrival is checked against the last
//! [`SUPPORT_WINDOW`] rejected ones by PCM's pairwise test (`ClosureModel::pair_chi2`: do the two
//! agree up to one common error of the map between their ends?); when it and at least two of them agree
//! pairwise ([`SUPPORT_GROUP`]), all come back at once: several closures that see the same error of the
//! map (a slip, a drift beyond the σ) are evidence against the map, not against themselves.
//!
//! **Cost.** One Dijkstra over the taken links, stopped at `j`, and one 3×3 sum per link of the path,
//! per test; no factorisation. On the 16-minute bags 0.14–0.22 s for 1 423–1 580 closures (≈ 0.1 ms a
//! closure); on `hard`, with 200 closures rejected and re-tested, 5.3 s.
//!
//! **Measured** (five synthetic bags, threshold 16.27, σ_b = 0.01): every closure it rejected was right
//! within 0.10 m. They are the first closures after a minute or more of exploration, where the map is off
//! by decimetres to metres (the yaw-rate bias before the calibration has seen a loop, the distance
//! scale), and, on `hard`, the closures during the large correction that follows, where the map's
//! estimate (weighted in the map's units and held by Huber) is still decimetres off. The support groups
//! bring them back two closures later, but on `hard` the delays broke the run (ATE 0.165 → 1.228 m),
//! so the test is off by default.
use crate::consistency::{add3, b_rot, chi2_3, inverse, m_inv, m_of, mat_vec, mul, transpose, M3};
use crate::graph::Edge;
use crate::map::{Experience, ExperienceMap, Link};
use crate::params::{Backend, Params};
use cogmap_core::Pose2;
use serde::{Deserialize, Serialize};
use std::cmp::{Ordering, Reverse};
use std::collections::BinaryHeap;
use std::time::Instant;

/// The lever arm `L` that weighs a link's heading variance against its position variance in the path
/// search, metres: a heading error of a link moves what lies `L` beyond it by `L·δθ`. 1 m is the size
/// of the iRat's loops; it only chooses the path, the χ² is computed along it exactly.
pub const LEVER_ARM_M: f64 = 1.0;

/// `serde`'s `skip_serializing_if` for flags that are usually `false`.
pub(crate) fn is_false(b: &bool) -> bool {
    !*b
}

/// What the arrival test did in a run.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct ArrivalCounts {
    /// Loop closures tested when they arrived.
    pub tested: u64,
    /// Of those, rejected.
    pub rejected: u64,
    /// Rejected closures taken back by a later estimate.
    pub readmitted: u64,
    /// χ² evaluations (arrivals and re-tests).
    pub evaluations: u64,
    /// Links visited by the path searches, summed.
    pub visited: u64,
    /// Wall-clock seconds spent in the test (reported only: no result depends on it).
    pub seconds: f64,
}

/// The test's state kept by the map: the links taken (odometry and accepted closures) as an incidence
/// list, built as links arrive, and scratch for the path search.
#[derive(Debug, Clone, Default)]
pub(crate) struct Arrival {
    /// Per experience: the taken links (indices into the map's links) that touch it.
    incident: Vec<Vec<usize>>,
    /// Links `..synced` have been considered for `incident`.
    synced: usize,
    dist: Vec<f64>,
    parent: Vec<usize>,
    touched: Vec<usize>,
    pub(crate) counts: ArrivalCounts,
}

/// A Dijkstra key with a total order.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Key(f64);
impl Eq for Key {}
impl PartialOrd for Key {
    fn partial_cmp(&self, other: &Self) -> Option<Ordering> {
        Some(self.cmp(other))
    }
}
impl Ord for Key {
    fn cmp(&self, other: &Self) -> Ordering {
        self.0.total_cmp(&other.0)
    }
}

/// A link's measured covariance `Σ_e = (D Ω_e D)⁻¹` in the residual's (from-) frame.
pub(crate) fn measured_covariance(p: &Params, l: &Link) -> M3 {
    let (sxy, sth) = p.whitening();
    let d = [sxy.sqrt(), sxy.sqrt(), sth.sqrt()];
    let o = l.information_in_from_frame(p);
    inverse(&[0, 1, 2].map(|a| [0, 1, 2].map(|b| d[a] * o[a][b] * d[b])))
}

/// The path-search length of a link: `Σ_xx + Σ_yy + L²·Σ_θθ`.
fn path_length(s: &M3) -> f64 {
    s[0][0] + s[1][1] + LEVER_ARM_M * LEVER_ARM_M * s[2][2]
}

impl Arrival {
    /// Takes links `synced..upto` into the incidence list (rejected ones stay out).
    fn sync(&mut self, links: &[Link], experiences: usize, upto: usize) {
        if self.incident.len() < experiences {
            self.incident.resize(experiences, Vec::new());
        }
        for k in self.synced..upto.min(links.len()) {
            if !links[k].rejected {
                self.take(links, k);
            }
        }
        self.synced = self.synced.max(upto.min(links.len()));
    }

    fn take(&mut self, links: &[Link], k: usize) {
        let l = &links[k];
        let (a, b) = (l.from as usize, l.to as usize);
        if a.max(b) < self.incident.len() {
            self.incident[a].push(k);
            if b != a {
                self.incident[b].push(k);
            }
        }
    }

    /// The taken links of the least [`path_length`] from `from` to `to` (Dijkstra, ties by experience id),
    /// each with `+1` when the path walks it from its `from` to its `to` and `−1` the other way, and how
    /// many links the search looked at; `None` when `to` cannot be reached.
    fn path(&mut self, p: &Params, links: &[Link], from: usize, to: usize) -> (Option<Vec<(usize, f64)>>, u64) {
        let n = self.incident.len();
        if from >= n || to >= n {
            return (None, 0);
        }
        if self.dist.len() < n {
            self.dist.resize(n, f64::INFINITY);
            self.parent.resize(n, usize::MAX);
        }
        for &v in &self.touched {
            self.dist[v] = f64::INFINITY;
            self.parent[v] = usize::MAX;
        }
        self.touched.clear();
        let mut heap = BinaryHeap::new();
        self.dist[from] = 0.0;
        self.touched.push(from);
        heap.push(Reverse((Key(0.0), from)));
        let mut visited = 0u64;
        let mut found = false;
        while let Some(Reverse((Key(d), u))) = heap.pop() {
            if d > self.dist[u] {
                continue;
            }
            if u == to {
                found = true;
                break;
            }
            for &k in &self.incident[u] {
                visited += 1;
                let l = &links[k];
                let v = if l.from as usize == u { l.to as usize } else { l.from as usize };
                let nd = d + path_length(&measured_covariance(p, l));
                if nd < self.dist[v] {
                    if self.dist[v].is_infinite() {
                        self.touched.push(v);
                    }
                    self.dist[v] = nd;
                    self.parent[v] = k;
                    heap.push(Reverse((Key(nd), v)));
                }
            }
        }
        if !found {
            return (None, visited);
        }
        let mut path = Vec::new();
        let mut v = to;
        while v != from {
            let k = self.parent[v];
            let l = &links[k];
            let forward = l.to as usize == v;
            path.push((k, if forward { 1.0 } else { -1.0 }));
            v = if forward { l.from as usize } else { l.to as usize };
        }
        (Some(path), visited)
    }
}

/// A loop closure's linear model against the current poses: its path of taken links, residual `r`,
/// `K = ∂r/∂e_j · M(p_j)`, the path's `V`, the closure's own `Σ_c`, and `χ² = rᵀ S⁻¹ r`.
#[derive(Debug, Clone)]
pub(crate) struct ClosureModel {
    path: Vec<(usize, f64)>,
    r: [f64; 3],
    k: M3,
    /// `V` of the links' own errors.
    v: M3,
    /// `u = Σ ±G_e (0, 0, Δt_e)ᵀ`: how a yaw-rate bias moves `q_j − q_i` along the path.
    u: [f64; 3],
    sigma: M3,
    pub(crate) chi2: f64,
}

/// `G_e (0, 0, Δt_e)ᵀ` of link `l`: what a yaw-rate bias of 1 rad/s does to `q_to − q_from`
/// (`M(p_to)⁻¹` of a heading change `Δt_e`).
fn bias_term(l: &Link, experiences: &[Experience]) -> [f64; 3] {
    let to = experiences[l.to as usize].pose;
    [to.y * l.delta_time_s, -to.x * l.delta_time_s, l.delta_time_s]
}

/// `V + σ_b² u uᵀ`.
fn with_bias(v: &M3, u: &[f64; 3], sigma_b: f64) -> M3 {
    [0, 1, 2].map(|a| [0, 1, 2].map(|b| v[a][b] + sigma_b * sigma_b * u[a] * u[b]))
}

/// `G_e Σ_e G_eᵀ` of link `l` at the poses of `experiences`, `G_e = M(p_to)⁻¹ B(θ_from)`.
fn link_term(p: &Params, l: &Link, experiences: &[Experience]) -> M3 {
    let pose = |id: u32| experiences[id as usize].pose;
    let g = mul(&m_inv(&pose(l.to)), &b_rot(pose(l.from).theta));
    mul(&mul(&g, &measured_covariance(p, l)), &transpose(&g))
}

impl ClosureModel {
    /// The model of closure `c` (with its yaw-rate-calibrated measurement `delta`) at the poses of
    /// `experiences`, given the taken links `path` between its ends (module documentation).
    pub(crate) fn new(
        p: &Params,
        links: &[Link],
        experiences: &[Experience],
        c: &Link,
        delta: Pose2,
        path: Vec<(usize, f64)>,
    ) -> ClosureModel {
        let (mut v, mut u) = ([[0.0; 3]; 3], [0.0; 3]);
        for &(k, sign) in &path {
            v = add3(&v, &link_term(p, &links[k], experiences), 1.0);
            let b = bias_term(&links[k], experiences);
            u = [0, 1, 2].map(|a| u[a] + sign * b[a]);
        }
        let pose = |id: u32| experiences[id as usize].pose;
        let edge = Edge { from: c.from as usize, to: c.to as usize, delta, information: [[0.0; 3]; 3], offset: None };
        let (r, (_, jj)) = edge.linearize(&pose(c.from), &pose(c.to));
        let k = mul(&jj, &m_of(&pose(c.to)));
        let sb = p.closure_check_yaw_rate_sigma_rad_s;
        // the closure's own heading carries the bias of the odometry since its start, independently
        let mut sigma = measured_covariance(p, c);
        sigma[2][2] += (sb * c.delta_time_s).powi(2);
        let chi2 = chi2_3(&innovation(&k, &with_bias(&v, &u, sb), &sigma), &r);
        ClosureModel { path, r, k, v, u, sigma, chi2 }
    }

    /// The pairwise χ² of closures `a` and `b` (3 degrees of freedom): whether they agree with each other
    /// up to one common error `δ` of the map between their two ends, the loop that `a`, the map between
    /// their matched experiences, `b` reversed and the map between their starts make (PCM's pairwise test,
    /// Mangelson et al. 2018). The links their paths share (walked the same way) act on both closures as
    /// the same `q`-difference, so they go into `δ`; each keeps the rest of its path and its own `Σ_c`,
    /// `W_c = (K_c V_c,own K_cᵀ + Σ_c)⁻¹`, and
    ///
    /// ```text
    /// χ²_ab = min_δ Σ_c (r_c + K_c δ)ᵀ W_c (r_c + K_c δ) = Σ_c r_cᵀ W_c r_c − βᵀ A⁻¹ β,
    /// A = Σ_c K_cᵀ W_c K_c,   β = Σ_c K_cᵀ W_c r_c
    /// ```
    ///
    /// Two closures that both see the same gross error of the map (a slip of the odometry, a drift
    /// beyond its σ) agree; a wrong closure and a right one, or two wrong ones to unrelated places, do not.
    pub(crate) fn pair_chi2(
        &self,
        other: &ClosureModel,
        p: &Params,
        links: &[Link],
        experiences: &[Experience],
    ) -> f64 {
        let signs: std::collections::HashMap<usize, f64> = self.path.iter().copied().collect();
        let (mut shared, mut shared_u) = ([[0.0; 3]; 3], [0.0; 3]);
        for &(k, sign) in &other.path {
            if signs.get(&k) == Some(&sign) {
                shared = add3(&shared, &link_term(p, &links[k], experiences), 1.0);
                let b = bias_term(&links[k], experiences);
                shared_u = [0, 1, 2].map(|a| shared_u[a] + sign * b[a]);
            }
        }
        let sb = p.closure_check_yaw_rate_sigma_rad_s;
        let (mut total, mut a, mut beta) = (0.0, [[0.0; 3]; 3], [0.0; 3]);
        for m in [self, other] {
            let own_u = [0, 1, 2].map(|i| m.u[i] - shared_u[i]);
            let own = with_bias(&add3(&m.v, &shared, -1.0), &own_u, sb);
            let w = inverse(&innovation(&m.k, &own, &m.sigma));
            let wr = mat_vec(&w, &m.r);
            total += (0..3).map(|i| m.r[i] * wr[i]).sum::<f64>();
            let kt = transpose(&m.k);
            a = add3(&a, &mul(&mul(&kt, &w), &m.k), 1.0);
            let kwr = mat_vec(&kt, &wr);
            beta = [0, 1, 2].map(|i| beta[i] + kwr[i]);
        }
        let explained = chi2_3(&symmetric(&a), &beta);
        (total - explained).max(0.0)
    }
}

/// `K V Kᵀ + Σ_c`, symmetrised.
fn innovation(k: &M3, v: &M3, sigma: &M3) -> M3 {
    symmetric(&add3(&mul(&mul(k, v), &transpose(k)), sigma, 1.0))
}

fn symmetric(s: &M3) -> M3 {
    [0, 1, 2].map(|a| [0, 1, 2].map(|b| 0.5 * (s[a][b] + s[b][a])))
}

/// Rejected closures a new rejected one is checked against for mutual support, the most recent first.
pub const SUPPORT_WINDOW: usize = 16;
/// The smallest group of mutually consistent rejected closures that comes back together (the new one
/// and at least two others that agree with it and with each other).
pub const SUPPORT_GROUP: usize = 3;

impl ExperienceMap {
    /// Whether the arrival test runs: [`Params::closure_check_chi2`] `> 0`, closures that keep the
    /// odometry (their information is measured) and the `huber_lm` back end.
    pub(crate) fn checks_closures(&self) -> bool {
        self.params.closure_check_chi2 > 0.0
            && self.odometry.closure_keeps_odometry
            && self.params.backend == Backend::HuberLm
    }

    /// The model of link `k` (a loop closure) against the current poses over the taken links; `None` when
    /// its ends are not joined by taken links.
    fn closure_model(&mut self, k: usize) -> Option<ClosureModel> {
        let c = self.links[k];
        let (path, visited) = self.arrival.path(&self.params, &self.links, c.from as usize, c.to as usize);
        self.arrival.counts.evaluations += 1;
        self.arrival.counts.visited += visited;
        let delta = crate::calibration::calibrated_delta(&c, self.yaw_rate_bias);
        Some(ClosureModel::new(&self.params, &self.links, &self.experiences, &c, delta, path?))
    }

    /// The arrival test of the newest link, a loop closure just made: marks it
    /// [`rejected`](Link::rejected) when its χ² against the current map exceeds
    /// [`Params::closure_check_chi2`]; a rejected one that, with at least two earlier rejected closures
    /// (of the last [`SUPPORT_WINDOW`]), makes a group whose every pair is consistent
    /// ([`ClosureModel::pair_chi2`] within the threshold) comes back with them at once. Returns whether the
    /// newest link ends up taken.
    pub(crate) fn test_arrival(&mut self) -> bool {
        if !self.checks_closures() || self.links.is_empty() {
            return true;
        }
        let start = Instant::now();
        let k = self.links.len() - 1;
        let limit = self.params.closure_check_chi2;
        self.arrival.sync(&self.links, self.experiences.len(), k);
        self.arrival.counts.tested += 1;
        let model = self.closure_model(k);
        let rejected = model.as_ref().is_some_and(|m| m.chi2 > limit);
        self.links[k].rejected = rejected;
        let mut taken = !rejected;
        if rejected {
            self.arrival.counts.rejected += 1;
            if let Some(model) = model {
                taken = self.support_group(k, &model);
            }
        }
        self.arrival.sync(&self.links, self.experiences.len(), k + 1);
        self.arrival.counts.seconds += start.elapsed().as_secs_f64();
        taken
    }

    /// The mutual-support test of the rejected closure `k` (model `model`): a greedy group of the last
    /// [`SUPPORT_WINDOW`] rejected closures consistent with `k` and with each other; when it reaches
    /// [`SUPPORT_GROUP`] with `k`, all come back. Returns whether they did.
    fn support_group(&mut self, k: usize, model: &ClosureModel) -> bool {
        let limit = self.params.closure_check_chi2;
        let earlier: Vec<usize> = (0..k).rev().filter(|&e| self.links[e].rejected).take(SUPPORT_WINDOW).collect();
        let mut group: Vec<(usize, ClosureModel)> = Vec::new();
        for e in earlier {
            let Some(m) = self.closure_model(e) else { continue };
            let (links, exps, p) = (&self.links, &self.experiences, &self.params);
            let fits = model.pair_chi2(&m, p, links, exps) <= limit
                && group.iter().all(|(_, g)| g.pair_chi2(&m, p, links, exps) <= limit);
            if fits {
                group.push((e, m));
            }
        }
        if group.len() + 1 < SUPPORT_GROUP {
            return false;
        }
        for (e, _) in &group {
            self.readmit(*e);
        }
        self.links[k].rejected = false;
        self.arrival.counts.readmitted += group.len() as u64 + 1;
        true
    }

    /// Takes rejected closure `k` back: unmarked, in the taken links, its weight restored in the kept
    /// graph (the next optimisation solves with it).
    fn readmit(&mut self, k: usize) {
        self.links[k].rejected = false;
        if k < self.arrival.synced {
            self.arrival.take(&self.links, k);
        }
        let edge = crate::map::link_edge(&self.params, &self.links[k], self.yaw_rate_bias, &self.noise);
        if let Some(e) = self.graph.edges.get_mut(k) {
            *e = edge;
        }
    }

    /// Tests every rejected closure again against the current map; those within
    /// [`Params::closure_check_chi2`] come back. Returns how many came back.
    pub(crate) fn readmit_closures(&mut self) -> usize {
        if !self.checks_closures() {
            return 0;
        }
        let start = Instant::now();
        self.arrival.sync(&self.links, self.experiences.len(), self.links.len());
        let mut back = 0;
        for k in 0..self.links.len() {
            if self.links[k].rejected && self.closure_model(k).is_some_and(|m| m.chi2 <= self.params.closure_check_chi2)
            {
                self.readmit(k);
                back += 1;
            }
        }
        self.arrival.counts.readmitted += back as u64;
        self.arrival.counts.seconds += start.elapsed().as_secs_f64();
        back
    }

    /// What the arrival test did so far.
    pub fn arrival_counts(&self) -> ArrivalCounts {
        self.arrival.counts
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use cogmap_core::{ActionKind, Odometry, OdometryParams, Stamp, TopologicalAction};
    use std::f64::consts::FRAC_PI_2;

    /// A synthetic run: exact odometry (or odometry that misses some of the motion), experiences every
    /// 0.1 m around a 1 m square, the accumulator starting east.
    struct Walk {
        map: ExperienceMap,
        t: f64,
        /// Where the robot really is (the odometry may disagree).
        truth: Pose2,
        /// Ground truth of every experience, by id.
        places: Vec<Pose2>,
    }

    impl Walk {
        fn new(params: Params) -> Walk {
            let params = Params { closure_check_chi2: CHI2_3_999, ..params };
            let odometry = OdometryParams { exp_initial_em_deg: 0.0, ..OdometryParams::default() };
            let mut map = ExperienceMap::new(params, odometry);
            map.on_odometry(&Odometry::new(Stamp::from_secs_f64(0.0), 0.0, 0.0));
            let mut w = Walk { map, t: 0.0, truth: Pose2::default(), places: Vec::new() };
            w.act(ActionKind::CreateNode, 0);
            w
        }

        fn act(&mut self, kind: ActionKind, dest_id: u32) -> Option<cogmap_core::MapCorrection> {
            let src_id = self.map.current_experience().unwrap_or(0);
            let stamp = Stamp::from_secs_f64(self.t);
            if kind == ActionKind::CreateNode {
                self.places.push(self.truth);
            }
            let dest_id = if kind == ActionKind::CreateNode { self.places.len() as u32 - 1 } else { dest_id };
            self.map.on_action(&TopologicalAction { stamp, kind, src_id, dest_id, relative_rad: 0.0 }).unwrap()
        }

        /// One 0.1 s odometry sample of twist `(v, ω)`; the robot really moves by `(v, ω)·truth_scale`.
        fn step(&mut self, v: f64, omega: f64, odometry_scale: f64) {
            self.t += 0.1;
            self.map.on_odometry(&Odometry::new(Stamp::from_secs_f64(self.t), v * odometry_scale, omega));
            let th = self.truth.theta + omega * 0.1;
            self.truth = Pose2::new(self.truth.x + v * 0.1 * th.cos(), self.truth.y + v * 0.1 * th.sin(), th);
        }

        /// 0.1 m straight ahead, then a new experience (or, with `closure`, a loop closure to the
        /// experience of lap 1 nearest the robot's true place and then a new experience).
        fn advance(&mut self, odometry_scale: f64, closure: bool) {
            self.step(1.0, 0.0, odometry_scale);
            if closure {
                let nearest = self.nearest();
                self.act(ActionKind::CreateEdge, nearest);
            }
        }

        fn nearest(&self) -> u32 {
            let d = |p: &Pose2| (p.x - self.truth.x).hypot(p.y - self.truth.y);
            (0..self.places.len()).min_by(|&a, &b| d(&self.places[a]).total_cmp(&d(&self.places[b]))).unwrap_or(0)
                as u32
        }

        /// `n` times: 0.1 m straight ahead with exact odometry, then a new experience.
        fn straight(&mut self, n: usize) {
            for _ in 0..n {
                self.advance(1.0, false);
                self.act(ActionKind::CreateNode, 0);
            }
        }

        /// A left turn by 90° on the spot (5 samples).
        fn turn(&mut self) {
            for _ in 0..5 {
                self.step(0.0, FRAC_PI_2 / 0.5, 1.0);
            }
        }

        /// One lap of the square, a new experience every 0.1 m, the last side ending where the lap began.
        fn lap(&mut self) {
            for side in 0..4 {
                for k in 0..10 {
                    self.step(1.0, 0.0, 1.0);
                    if !(side == 3 && k == 9) {
                        self.act(ActionKind::CreateNode, 0);
                    }
                }
                self.turn();
            }
        }

        fn poses(&self) -> Vec<Pose2> {
            self.map.experiences().iter().map(|e| e.pose).collect()
        }
    }

    #[test]
    fn the_whitening_turns_the_map_weights_into_the_measured_sigma() {
        let p = Params::default();
        let l = Link {
            from: 0,
            to: 1,
            d: 0.1,
            heading_rad: 0.3,
            facing_rad: 0.0,
            delta_time_s: 0.1,
            loop_closure: true,
            information: p.closure_information(),
            rejected: false,
        };
        let s = measured_covariance(&p, &l);
        // isotropic 17 mm in position (turned by the heading: still isotropic), 0.05 rad in heading
        assert!((s[0][0].sqrt() - 0.017).abs() < 1e-9 && (s[1][1].sqrt() - 0.017).abs() < 1e-9, "{s:?}");
        assert!((s[2][2].sqrt() - 0.05).abs() < 1e-9 && s[0][1].abs() < 1e-12, "{s:?}");
        let odo = Link { loop_closure: false, information: [[0.0; 3]; 3], ..l };
        let s = measured_covariance(&p, &odo);
        assert!((s[0][0].sqrt() - 0.002).abs() < 1e-9 && (s[2][2].sqrt() - 0.008).abs() < 1e-9, "{s:?}");
    }

    #[test]
    fn a_wrong_closure_is_rejected_on_arrival_and_does_not_move_the_map_and_a_correct_one_is_taken() {
        let mut w = Walk::new(Params::default());
        // most of a lap: the robot at (1.0, 0.5), 1.1 m from experience 0 along no odometry error at all
        w.straight(10);
        w.turn();
        w.straight(5);
        let before = w.poses();
        let links = w.map.links().len();
        let corr = w.act(ActionKind::CreateEdge, 0).expect("a correction");
        let l = *w.map.links().last().unwrap();
        assert_eq!(w.map.links().len(), links + 1, "the wrong closure is in the map");
        assert!(l.loop_closure && l.rejected, "{l:?}");
        assert_eq!(w.poses(), before, "a rejected closure does not move the map");
        assert!(corr.entries.iter().all(|e| e.optimised == before[e.id as usize]));
        assert_eq!(w.map.arrival_counts().rejected, 1);
        assert!(w.map.rejected_links()[links], "reported as rejected");
        // the mark is part of the map: saved and loaded with it
        let file = std::env::temp_dir().join(format!("cogmap-arrival-{}.json", std::process::id()));
        w.map.save(&file).expect("saves");
        let loaded =
            ExperienceMap::load(&file, w.map.params().clone(), w.map.odometry_params().clone()).expect("loads");
        let _ = std::fs::remove_file(&file);
        assert!(loaded.links()[links].rejected && loaded == w.map);
        // the wrong closure's χ² against the map is far beyond the threshold; what it would have done
        let model = w.map.closure_model(links).expect("joined");
        println!("wrong closure 1.1 m off: χ² {:.0} (threshold {:.2})", model.chi2, CHI2_3_999);
        assert!(model.chi2 > 10.0 * CHI2_3_999, "{}", model.chi2);
        // on to the end of the lap; the closure at the start is right and is taken
        w.straight(5);
        w.turn();
        w.straight(10);
        w.turn();
        w.straight(9);
        w.advance(1.0, false);
        w.turn();
        let k = w.map.links().len();
        w.act(ActionKind::CreateEdge, 0);
        let l = w.map.links()[k];
        assert!(l.loop_closure && !l.rejected && l.to == 0, "{l:?}");
        let c = w.map.closure_model(k).expect("joined");
        println!("the correct closure: χ² {:.3}", c.chi2);
        assert!(c.chi2 < 1.0, "{}", c.chi2);
        let counts = w.map.arrival_counts();
        assert_eq!((counts.tested, counts.rejected, counts.readmitted), (2, 1, 0), "{counts:?}");
        // the wrong closure is still out and still inconsistent with the closed loop
        assert!(w.map.links()[links].rejected);
        // the map is the map without the wrong closure: every experience within the 4 mm closure offset
        let worst = w.poses().iter().zip(&w.places).map(|(p, q)| (p.x - q.x).hypot(p.y - q.y)).fold(0.0, f64::max);
        println!("worst experience error after the lap: {worst:.4} m");
        assert!(worst < 0.005, "{worst}");
    }

    use crate::consistency::CHI2_3_999;

    #[test]
    fn rejected_closures_that_later_closures_support_come_back() {
        // lap 1 exact; on lap 2 the odometry misses 0.3 m at the start (the robot slipped forward), so
        // every closure of lap 2 says the robot is 0.3 m ahead of where the map puts it
        let mut w = Walk::new(Params::default());
        w.lap();
        let k0 = w.map.links().len();
        w.advance(1.0, true);
        assert!(!w.map.links()[k0].rejected, "the first lap closes");
        for _ in 0..3 {
            w.step(1.0, 0.0, 0.0);
        }
        let mut marks = Vec::new();
        let mut history = Vec::new();
        for _ in 0..9 {
            w.act(ActionKind::CreateNode, 0);
            w.advance(1.0, true);
            marks.push(w.map.links().len() - 1);
            let flags: Vec<bool> = marks.iter().map(|&k| w.map.links()[k].rejected).collect();
            history.push(flags);
        }
        let first = w.map.links()[marks[0]];
        assert_eq!(first.to, 5, "lap 2's first closure is to the experience 0.5 m along lap 1");
        let counts = w.map.arrival_counts();
        println!("slip of 0.3 m: {counts:?}");
        for (k, h) in history.iter().enumerate() {
            println!("after closure {}: rejected {:?}", k + 1, h);
        }
        let err = |poses: &[Pose2]| {
            poses.iter().zip(&w.places).skip(40).map(|(p, q)| (p.x - q.x).hypot(p.y - q.y)).fold(0.0, f64::max)
        };
        let created: Vec<Pose2> = w.map.experiences().iter().map(|e| e.created).collect();
        let (e0, e1) = (err(&created), err(&w.poses()));
        println!("lap 2's worst experience error: {e0:.3} m as created, {e1:.3} m in the map");
        // the first two are rejected alone and wait (0.3 m against a map that is sure to within centimetres)
        assert_eq!(history[1], vec![true, true]);
        // the third agrees with both: the three come back together
        assert_eq!(history[2], vec![false, false, false]);
        // the next two are rejected too (the map keeps much of the slip: Huber holds the one odometry
        // link that absorbs it) and come back with the sixth; after that the map agrees with lap 1
        assert_eq!(history[4], vec![false, false, false, true, true]);
        assert_eq!((counts.rejected, counts.readmitted), (6, 6), "{counts:?}");
        assert!(history[8].iter().all(|&r| !r));
        assert!(e1 < 0.5 * e0, "{e0} → {e1}");
    }

    #[test]
    fn openratslams_parameters_do_not_check() {
        let mut w = Walk::new(Params { backend: Backend::HuberLm, ..Params::openratslam() });
        w.map.params.closure_check_chi2 = Params::openratslam().closure_check_chi2;
        assert!(!w.map.checks_closures());
        w.straight(10);
        w.act(ActionKind::CreateEdge, 0);
        assert!(!w.map.links().last().unwrap().rejected);
        assert_eq!(w.map.arrival_counts(), ArrivalCounts::default());
    }
}
