//! [`ExperienceMap`]: experiences, links from accumulated odometry (OpenRatSLAM's `ExperienceMap`), and
//! the optimisation after every loop closure.
use crate::error::{MapError, MapWarning};
use crate::graph::{relax_in_order, Edge, PoseGraph};
use crate::noise::NoiseModel;
use crate::params::{Backend, Params, SolverParams};
use crate::solve::{SolveReport, Solver, Termination};
use cogmap_core::{
    angle, ActionKind, CorrectionEntry, MapCorrection, OdomStep, Odometry, OdometryClock, OdometryParams, Pose2, Stamp,
    TopologicalAction,
};
use serde::{Deserialize, Serialize};
use std::time::Instant;

/// An experience `e_i = (x_i, y_i, θ_i)`: a node of the map.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Experience {
    /// Id: its index in [`ExperienceMap::experiences`] (0, 1, 2, … in order of creation).
    pub id: u32,
    /// Current pose (after the latest optimisation), world frame, `θ` in `(−π, π]`.
    pub pose: Pose2,
    /// Pose at creation (`p_org`, `θ_org` of Zeng et al. §2.3).
    pub created: Pose2,
    /// Stamp of the action that created it.
    pub stamp: Stamp,
}

/// A link `e_ij`: the odometry accumulated from experience `from` until the switch to `to`, in the frame
/// of `from` (OpenRatSLAM's `Link`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Link {
    /// Experience the link starts at, `i`.
    pub from: u32,
    /// Experience the link ends at, `j`.
    pub to: u32,
    /// Distance travelled (straight line), metres: `d = |(Δx, Δy)|`.
    pub d: f64,
    /// Direction of the displacement relative to `θ_from`, radians: `signed_delta(θ_from, atan2(Δy, Δx))`.
    pub heading_rad: f64,
    /// Heading change, radians: `signed_delta(θ_from, wrap(facing + relative_rad))`.
    pub facing_rad: f64,
    /// Odometry time accumulated since `from` became current, seconds.
    pub delta_time_s: f64,
    /// `true` for a `CREATE_EDGE` link (a loop closure), `false` for a `CREATE_NODE` link.
    pub loop_closure: bool,
    /// The link's own information matrix `Ω` (symmetric, positive semi-definite) in its own frame —
    /// rows and columns along the displacement, across it, heading — or all zeros (the default, and what
    /// older map files load as) for "not set": then the map weighs it by
    /// [`Params::link_information`]. [`Link::information_in_from_frame`] turns it into the residual's
    /// frame. A loop closure made with [`OdometryParams::closure_keeps_odometry`] carries the place-recognition
    /// uncertainty of [`Params::closure_information`] here.
    #[serde(default)]
    pub information: [[f64; 3]; 3],
    /// A loop closure the arrival test rejected ([`Params::closure_check_chi2`], the crate's `arrival`
    /// module): it stays in the map, is left out of the optimisation, and is taken back (`false` again)
    /// when a later estimate agrees with it. `false` for every other link (and what older map files load as).
    #[serde(default, skip_serializing_if = "crate::arrival::is_false")]
    pub rejected: bool,
}

impl Link {
    /// The link as a pose-graph constraint: displacement `d·(cos h, sin h)` and rotation `facing`.
    pub fn delta(&self) -> Pose2 {
        let (s, c) = self.heading_rad.sin_cos();
        Pose2::new(self.d * c, self.d * s, self.facing_rad)
    }

    /// Whether [`information`](Self::information) is set (any entry non-zero).
    pub fn has_information(&self) -> bool {
        self.information.iter().flatten().any(|&v| v != 0.0)
    }

    /// The information matrix of the residual of Eq. (9) (from-frame, [`Edge::residual`]): the link's
    /// own `Ω` when set, rotated by the displacement direction `h` (`R Ω Rᵀ`, `R` = rotation by `h` on
    /// the position rows), otherwise `p`'s [`Params::link_information`].
    pub fn information_in_from_frame(&self, p: &Params) -> [[f64; 3]; 3] {
        if !self.has_information() {
            return p.link_information(self.loop_closure);
        }
        rotate_information(&self.information, self.heading_rad)
    }
}

/// OpenRatSLAM's odometry accumulators (`accum_delta_x`, `accum_delta_y`, `accum_delta_facing`,
/// `accum_delta_time_s`): the motion since the current experience, in the world frame.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Accumulator {
    /// Δx since the current experience, metres (world frame).
    pub x: f64,
    /// Δy since the current experience, metres.
    pub y: f64,
    /// Absolute heading of the robot, radians in `(−π, π]`.
    pub facing: f64,
    /// Seconds of odometry since the current experience.
    pub time_s: f64,
}

/// The experience map: a topological-metric graph built from `TopologicalAction`s and odometry, optimised
/// after every loop closure by Huber-robust least squares (or OpenRatSLAM's relaxation).
#[derive(Debug)]
pub struct ExperienceMap {
    pub(crate) params: Params,
    pub(crate) odometry: OdometryParams,
    pub(crate) experiences: Vec<Experience>,
    pub(crate) links: Vec<Link>,
    /// Outgoing links of each experience (indices into `links`), OpenRatSLAM's `links_from`.
    links_from: Vec<Vec<usize>>,
    pub(crate) current: Option<u32>,
    /// With [`OdometryParams::closure_keeps_odometry`]: the experience the accumulators count from when it is
    /// not the current one (after a loop closure, the last experience the robot was placed at by
    /// odometry). `None`: the current experience.
    pub(crate) anchor: Option<u32>,
    pub(crate) accum: Accumulator,
    pub(crate) clock: OdometryClock,
    /// Stamp of the latest action applied ([`ExperienceMap::last_action`]).
    pub(crate) last_action: Option<Stamp>,
    last_solve: Option<SolveReport>,
    warnings: Vec<MapWarning>,
    solver: Solver,
    /// The graph last optimised ([`pose_graph`](ExperienceMap::pose_graph) kept between optimisations:
    /// links are only appended, so each optimisation appends the new ones instead of rebuilding it).
    pub(crate) graph: PoseGraph,
    /// With [`Params::calibrate_yaw_rate_bias`]: the odometry's yaw-rate bias taken out of every link,
    /// rad/s ([`crate::calibration`]), estimated after each optimisation.
    pub(crate) yaw_rate_bias: f64,
    /// Loop closures whose winding [`choose_winding`](Self::choose_winding) turned.
    windings: usize,
    /// The arrival test of loop closures ([`crate::arrival`]).
    pub(crate) arrival: crate::arrival::Arrival,
    /// With [`Params::estimate_link_noise`]: the links' variance factors ([`crate::noise`]), estimated
    /// from the optimised map as the loop closures grow.
    pub(crate) noise: NoiseModel,
    /// With [`Params::closure_revisit_offset`]: the revisits, their offset vertices and the graph's
    /// vertex order ([`crate::revisit::Revisits`]).
    pub(crate) revisits: crate::revisit::Revisits,
}

fn kind_name(kind: ActionKind) -> &'static str {
    match kind {
        ActionKind::CreateNode => "CREATE_NODE",
        ActionKind::CreateEdge => "CREATE_EDGE",
        ActionKind::SetNode => "SET_NODE",
    }
}

impl ExperienceMap {
    /// An empty map that reads odometry as `odometry` says; the odometry accumulator starts at `(0, 0)`
    /// facing [`OdometryParams::exp_initial_em_deg`].
    pub fn new(params: Params, odometry: OdometryParams) -> ExperienceMap {
        let accum = Accumulator {
            x: 0.0,
            y: 0.0,
            facing: angle::wrap_pi(odometry.exp_initial_em_deg.to_radians()),
            time_s: 0.0,
        };
        let clock = odometry.clock();
        ExperienceMap {
            params,
            odometry,
            experiences: Vec::new(),
            links: Vec::new(),
            links_from: Vec::new(),
            current: None,
            anchor: None,
            accum,
            clock,
            last_action: None,
            last_solve: None,
            warnings: Vec::new(),
            solver: Solver::new(),
            graph: PoseGraph::default(),
            yaw_rate_bias: 0.0,
            windings: 0,
            noise: NoiseModel::default(),
            arrival: crate::arrival::Arrival::default(),
            revisits: crate::revisit::Revisits::default(),
        }
    }

    /// Rebuilds a map from saved state (checked by the caller).
    pub(crate) fn from_parts(
        (params, odometry): (Params, OdometryParams),
        experiences: Vec<Experience>,
        links: Vec<Link>,
        current: Option<u32>,
        accum: Accumulator,
        clock: OdometryClock,
        last_action: Option<Stamp>,
    ) -> ExperienceMap {
        let mut links_from = vec![Vec::new(); experiences.len()];
        for (k, l) in links.iter().enumerate() {
            links_from[l.from as usize].push(k);
        }
        let clock = odometry.apply_to(clock);
        let mut map = ExperienceMap {
            experiences,
            links,
            links_from,
            current,
            accum,
            clock,
            last_action,
            ..ExperienceMap::new(params, odometry)
        };
        map.estimate_yaw_rate_bias();
        map
    }

    /// How many loop closures the map closed the other way round than their wrapped heading said: a
    /// first long loop whose odometry had turned by more than π, which only another winding closes in
    /// position (with [`Params::calibrate_yaw_rate_bias`]; see the README, "Calibrating the noise model
    /// and the distance to the robot").
    pub fn closure_windings(&self) -> usize {
        self.windings
    }

    /// The odometry's yaw-rate bias the links are corrected by, rad/s (0 unless
    /// [`Params::calibrate_yaw_rate_bias`]).
    pub fn yaw_rate_bias(&self) -> f64 {
        self.yaw_rate_bias
    }

    /// Re-estimates [`yaw_rate_bias`](Self::yaw_rate_bias) from the current poses and, when it changed,
    /// re-makes the kept graph's constraints with it.
    fn estimate_yaw_rate_bias(&mut self) {
        if !(self.params.calibrate_yaw_rate_bias && self.odometry.closure_keeps_odometry) {
            return;
        }
        let Some(b) = crate::calibration::yaw_rate_bias(&self.links, &self.experiences) else { return };
        if (b - self.yaw_rate_bias).abs() > crate::calibration::BIAS_STEP {
            self.set_yaw_rate_bias(b);
        }
    }

    /// Takes the yaw-rate bias `b` (rad/s) out of every link and re-makes the kept graph's constraints
    /// with it.
    fn set_yaw_rate_bias(&mut self, b: f64) {
        self.yaw_rate_bias = b;
        for (e, l) in self.graph.edges.iter_mut().zip(&self.links) {
            e.delta = crate::calibration::calibrated_delta(l, b);
        }
    }

    /// The parameters.
    pub fn params(&self) -> &Params {
        &self.params
    }

    /// How it reads odometry.
    pub fn odometry_params(&self) -> &OdometryParams {
        &self.odometry
    }

    /// The stamp of the last odometry sample the clock accepted or saw first (`None` before any).
    pub fn odometry_stamp(&self) -> Option<Stamp> {
        self.clock.previous()
    }

    /// Integrates one odometry sample into the accumulators (OpenRatSLAM `on_odo`), `Δt` from the stamps:
    ///
    /// ```text
    /// facing ← wrap(facing + ω·Δt);  x += v·Δt·cos(facing);  y += v·Δt·sin(facing);  t += Δt
    /// ```
    ///
    /// Returns what the clock made of the sample (rejected samples change nothing).
    pub fn on_odometry(&mut self, odo: &Odometry) -> OdomStep {
        let step = self.clock.step(odo);
        if let OdomStep::Move { dt, v, omega } = step {
            let a = &mut self.accum;
            a.facing = angle::wrap_pi(a.facing + omega * dt);
            a.x += v * dt * a.facing.cos();
            a.y += v * dt * a.facing.sin();
            a.time_s += dt;
        }
        step
    }

    /// Applies one action of the attractor network (OpenRatSLAM `action_callback`), then corrects the map:
    ///
    /// - `CREATE_NODE`: appends experience `len()` at the current experience's pose plus the accumulated
    ///   displacement, heading `facing` (the first at the accumulated pose itself), links the current
    ///   experience to it, and makes it current. `dest_id` is not used (OpenRatSLAM appends too); a
    ///   `dest_id` other than the appended id is recorded as [`MapWarning::IdMismatch`].
    /// - `CREATE_EDGE`: links `src_id → dest_id` with `relative_rad` added to the facing (unless a link
    ///   between the two exists in either direction), makes `dest_id` current, and optimises.
    /// - `SET_NODE`: makes `dest_id` current.
    ///
    /// Making an experience current (when it is not already) resets the accumulators to `(0, 0)`, facing
    /// `θ_dest + relative_rad`, time 0. With [`Backend::HuberLm`] the map is optimised after every
    /// `CREATE_EDGE`; with [`Backend::Relaxation`] it is relaxed after every action, as OpenRatSLAM does.
    ///
    /// Returns `Some(correction)` after every `CREATE_EDGE` (even when no pose moved), `None` otherwise.
    ///
    /// # Errors
    /// [`MapError::EmptyMap`] for `CREATE_EDGE`/`SET_NODE` before any experience and
    /// [`MapError::UnknownExperience`] for an id the map does not have; the map is then unchanged.
    pub fn on_action(&mut self, action: &TopologicalAction) -> Result<Option<MapCorrection>, MapError> {
        let kind = kind_name(action.kind);
        if action.kind != ActionKind::CreateNode {
            if self.experiences.is_empty() {
                return Err(MapError::EmptyMap { kind });
            }
            let count = self.experiences.len();
            for (field, id) in [("src_id", action.src_id), ("dest_id", action.dest_id)] {
                let needed = field == "dest_id" || action.kind == ActionKind::CreateEdge;
                if needed && id as usize >= count {
                    return Err(MapError::UnknownExperience { kind, field, id, count });
                }
            }
        }
        self.last_action = self.last_action.max(Some(action.stamp));
        match action.kind {
            ActionKind::CreateNode => {
                let id = self.experiences.len() as u32;
                if action.dest_id != id {
                    self.warnings.push(MapWarning::IdMismatch { sent: action.dest_id, appended: id });
                }
                if let Some(cur) = self.current {
                    if action.src_id != cur {
                        self.warnings.push(MapWarning::SourceNotCurrent { src_id: action.src_id, current: Some(cur) });
                    }
                }
                let pose = self.robot_pose();
                self.experiences.push(Experience { id, pose, created: pose, stamp: action.stamp });
                self.links_from.push(Vec::new());
                if let Some(base) = self.odometry_base() {
                    self.create_link(base, id, 0.0, false);
                }
                self.set_experience(id, 0.0);
                if self.params.backend == Backend::Relaxation {
                    self.relax();
                }
                Ok(None)
            }
            ActionKind::CreateEdge => {
                if self.current != Some(action.src_id) {
                    self.warnings.push(MapWarning::SourceNotCurrent { src_id: action.src_id, current: self.current });
                }
                // a closure the arrival test rejects stays in the map with no weight: the map does not move
                let mut taken = false;
                if self.odometry.closure_keeps_odometry {
                    if let Some(base) = self.odometry_base() {
                        taken =
                            self.create_closure_from(base, action.dest_id, action.relative_rad) && self.test_arrival();
                        if taken {
                            self.choose_winding();
                        }
                        self.anchor = Some(base).filter(|_| base != action.dest_id);
                        self.current = Some(action.dest_id);
                    }
                } else {
                    self.create_link(action.src_id, action.dest_id, action.relative_rad, true);
                    self.set_experience(action.dest_id, action.relative_rad);
                }
                self.optimise();
                if taken && self.readmit_closures() > 0 {
                    self.optimise();
                }
                Ok(Some(self.correction(action.stamp)))
            }
            ActionKind::SetNode => {
                self.set_experience(action.dest_id, action.relative_rad);
                if self.params.backend == Backend::Relaxation {
                    self.relax();
                }
                Ok(None)
            }
        }
    }

    /// The experience the accumulators count from: the anchor after a loop closure made with
    /// [`OdometryParams::closure_keeps_odometry`], else the current experience.
    fn odometry_base(&self) -> Option<u32> {
        self.anchor.or(self.current)
    }

    /// Whether loop closures are measured through their revisit's offset vertex
    /// ([`Params::closure_revisit_offset`], where it applies).
    fn revisit_offsets(&self) -> bool {
        let p = &self.params;
        p.closure_revisit_offset
            && self.odometry.closure_keeps_odometry
            && p.backend == Backend::HuberLm
            && !p.estimate_link_noise
            && p.closure_check_chi2 <= 0.0
    }

    /// Whether a link between `a` and `b` exists in either direction.
    fn linked(&self, a: u32, b: u32) -> bool {
        let from = |a: u32, b: u32| self.links_from[a as usize].iter().any(|&k| self.links[k].to == b);
        from(a, b) || from(b, a)
    }

    /// The loop closure of [`OdometryParams::closure_keeps_odometry`]: the robot's pose relative to `base` (exact
    /// odometry since the robot was placed there) composed with the expected pose of the matched
    /// experience `to` relative to the robot, `(−closure_offset_along_m, 0, relative_rad)`: the robot is
    /// `closure_offset_along_m` along its path from `to` when the view matches. Its information is
    /// [`Params::closure_information`] (the robot's frame), or [`Params::closure_information_in_revisit`]
    /// when it continues a revisit ([`crate::revisit::continues`]), turned into the frame of `base`. Skipped
    /// when `base` is `to` or a link between the two exists.
    fn create_closure_from(&mut self, base: u32, to: u32, relative_rad: f64) -> bool {
        if base == to || self.linked(base, to) {
            return false;
        }
        let p = &self.params;
        let from = self.experiences[base as usize].pose;
        let robot = from.between(&self.robot_pose());
        let z = robot.compose(&Pose2::new(-p.closure_offset_along_m, 0.0, relative_rad));
        let heading_rad = z.y.atan2(z.x);
        // A closure that continues a revisit shares its error with the one before (crate::revisit):
        // measured through the revisit's offset, it keeps its own share of the variance
        let own = if self.revisit_offsets() {
            p.closure_information_with_revisit_offset()
        } else if crate::revisit::continues(&self.links, to) {
            p.closure_information_in_revisit()
        } else {
            p.closure_information()
        };
        // The robot's frame → the link's own frame (along the displacement): rotate by θ_robot − h.
        let information = rotate_information(&own, robot.theta - heading_rad);
        self.links.push(Link {
            from: base,
            to,
            d: z.x.hypot(z.y),
            heading_rad,
            facing_rad: z.theta,
            delta_time_s: self.accum.time_s,
            loop_closure: true,
            information,
            rejected: false,
        });
        self.links_from[base as usize].push(self.links.len() - 1);
        true
    }

    /// The winding of the newest link, a loop closure, when its heading disagrees with the map by more
    /// than [`WINDING_CHECK_RAD`] (with [`Params::calibrate_yaw_rate_bias`]): a yaw-rate bias the
    /// calibration has not seen yet (before a first long loop) may have turned the odometry by more than
    /// π around the loop, and the wrapped residual would then close it the other way round. Each winding
    /// `m ∈ {−1, 0, 1}` is tried as a bias spread evenly over the loop's time, `δb = (r + 2πm)/T`: the
    /// chain of odometry links from the matched experience `t` to the closure's start `f` (the creation
    /// chain, every link `i − 1 → i`) is dead-reckoned from `t` with it, and the closure then returns to
    /// `t` up to a position misclosure `e_m` (a wrong distance scale leaves a closed loop closed, a wrong
    /// turn does not). When `m = 0` leaves the loop open by more than [`WINDING_MISCLOSURE`] of its
    /// length and another winding closes it within that and in less than half the misclosure, the map
    /// takes that winding (of two that do, the one with the smaller bias: a symmetric loop, such as a
    /// circle, closes at more than one): its bias moves by `δb` and the loop's experiences are set where that dead
    /// reckoning puts them, so that the optimisation starts in its basin; otherwise nothing changes.
    fn choose_winding(&mut self) {
        if !(self.params.calibrate_yaw_rate_bias && self.odometry.closure_keeps_odometry)
            || self.params.backend != Backend::HuberLm
        {
            return;
        }
        let Some(closure) = self.links.last().copied().filter(|l| l.loop_closure) else { return };
        let (f, t) = (closure.from as usize, closure.to as usize);
        if t >= f || f + 1 != self.experiences.len() {
            return;
        }
        let bias = self.yaw_rate_bias;
        let (pf, pt) = (self.experiences[f].pose, self.experiences[t].pose);
        let r = angle::wrap_pi(pt.theta - pf.theta - crate::calibration::calibrated_delta(&closure, bias).theta);
        if r.abs() <= WINDING_CHECK_RAD {
            return;
        }
        // the chain's links t → t+1 → … → f
        let mut chain = vec![None; f - t];
        for l in self.links.iter().filter(|l| !l.loop_closure && l.to as usize > t && l.to as usize <= f) {
            if l.from + 1 != l.to {
                return;
            }
            chain[l.to as usize - t - 1] = Some(*l);
        }
        let Some(chain) = chain.into_iter().collect::<Option<Vec<Link>>>() else { return };
        let span = self.experiences[f].stamp.seconds_since(self.experiences[t].stamp) + closure.delta_time_s;
        if span <= 0.0 {
            return;
        }
        let reckon = |b: f64| -> (Vec<Pose2>, f64) {
            let mut poses = Vec::with_capacity(chain.len());
            let mut p = pt;
            for l in &chain {
                p = p.compose(&crate::calibration::calibrated_delta(l, b));
                poses.push(p);
            }
            let back = p.compose(&crate::calibration::calibrated_delta(&closure, b));
            (poses, (back.x - pt.x).hypot(back.y - pt.y))
        };
        let shift = |m: f64| bias + (r + std::f64::consts::TAU * m) / span;
        let (_, e0) = reckon(shift(0.0));
        let length: f64 = chain.iter().map(|l| l.d).sum::<f64>() + closure.d;
        let bound = WINDING_MISCLOSURE * length;
        if e0 <= bound {
            // the wrapped winding closes the loop: nothing to turn
            return;
        }
        let best = [-1.0, 1.0]
            .into_iter()
            .map(|m| (m, reckon(shift(m))))
            .filter(|(_, (_, e))| *e <= bound && *e < 0.5 * e0)
            .min_by(|a, b| shift(a.0).abs().total_cmp(&shift(b.0).abs()));
        let Some((m, (poses, _))) = best else { return };
        self.set_yaw_rate_bias(shift(m));
        let mut all: Vec<Pose2> = self.experiences.iter().map(|e| e.pose).collect();
        all[t + 1..=f].copy_from_slice(&poses);
        self.store_poses(&all);
        self.windings += 1;
    }

    /// OpenRatSLAM `on_create_link`: a link from `from` to `to` from the accumulators; skipped when a
    /// link between the two exists in either direction. Returns whether a link was made.
    fn create_link(&mut self, from: u32, to: u32, relative_rad: f64, loop_closure: bool) -> bool {
        if self.linked(from, to) {
            return false;
        }
        let th_from = self.experiences[from as usize].pose.theta;
        let a = self.accum;
        self.links.push(Link {
            from,
            to,
            d: a.x.hypot(a.y),
            heading_rad: angle::signed_delta(th_from, a.y.atan2(a.x)),
            facing_rad: angle::signed_delta(th_from, angle::wrap_pi(a.facing + relative_rad)),
            delta_time_s: a.time_s,
            loop_closure,
            information: [[0.0; 3]; 3],
            rejected: false,
        });
        self.links_from[from as usize].push(self.links.len() - 1);
        true
    }

    /// OpenRatSLAM `on_set_experience`: makes `id` current and resets the accumulators, unless it is
    /// current already.
    fn set_experience(&mut self, id: u32, relative_rad: f64) {
        if self.current == Some(id) && self.anchor.is_none() {
            return;
        }
        self.current = Some(id);
        self.anchor = None;
        let th = self.experiences[id as usize].pose.theta;
        self.accum = Accumulator { x: 0.0, y: 0.0, facing: angle::wrap_pi(th + relative_rad), time_s: 0.0 };
    }

    /// The map as a pose graph: experience poses, link constraints with [`Params::link_information`]
    /// (`Ω = diag(w_xy, w_xy, w_θ)`, loop closures with `closure_weight_xy`), experience 0 fixed; a closure
    /// the arrival test [`rejected`](Link::rejected) has `Ω = 0` (in `map.g2o` too).
    pub fn pose_graph(&self) -> PoseGraph {
        let p = &self.params;
        PoseGraph {
            poses: self.experiences.iter().map(|e| e.pose).collect(),
            ids: Vec::new(),
            edges: self.links.iter().map(|l| link_edge(p, l, self.yaw_rate_bias, &self.noise)).collect(),
            fixed: 0,
        }
    }

    /// Stores optimised poses. With [`OdometryParams::closure_keeps_odometry`] the robot moves rigidly with the
    /// experience its accumulators count from (OpenRatSLAM leaves them in the world frame).
    fn store_poses(&mut self, poses: &[Pose2]) {
        let base = self.odometry_base().map(|b| b as usize).filter(|&b| b < poses.len());
        let robot = base.map(|b| (self.experiences[b].pose, self.robot_pose()));
        for (e, p) in self.experiences.iter_mut().zip(poses) {
            e.pose = *p;
        }
        if let (Some(b), Some((old, robot)), true) = (base, robot, self.odometry.closure_keeps_odometry) {
            let new = poses[b].compose(&old.between(&robot));
            self.accum.x = new.x - poses[b].x;
            self.accum.y = new.y - poses[b].y;
            self.accum.facing = new.theta;
        }
    }

    /// Optimises Eq. (8) of Zeng et al. over all experiences (experience 0 fixed), warm-started from
    /// the current poses, with the configured back end. Returns the report (also kept as
    /// [`last_solve`](Self::last_solve)). A loop closure that adds at most
    /// [`defer_tolerance`](Params::defer_tolerance) of the cost may wait ([`Params::map_solver`]).
    pub fn optimise(&mut self) -> SolveReport {
        self.optimise_with(self.params.map_solver())
    }

    /// [`optimise`](Self::optimise) with the solver settings `solver`.
    fn optimise_with(&mut self, solver: SolverParams) -> SolveReport {
        if self.params.backend == Backend::Relaxation {
            return self.relax();
        }
        let offsets = self.revisit_offsets();
        let p = &self.params;
        let graph = &mut self.graph;
        if graph.edges.len() > self.links.len() {
            graph.edges.clear();
        }
        let known = graph.edges.len();
        let (bias, noise) = (self.yaw_rate_bias, self.noise);
        graph.edges.extend(self.links[known..].iter().map(|l| link_edge(p, l, bias, &noise)));
        graph.poses.clear();
        if offsets {
            // experiences and the revisits' offset vertices in the order they arrived; the closures
            // measured through their revisit's offset (the first of a revisit carries its prior)
            let r = &mut self.revisits;
            r.extend(&self.links, self.experiences.len());
            let prior = p.revisit_offset_prior();
            for (k, e) in graph.edges.iter_mut().enumerate() {
                let l = &self.links[k];
                e.from = r.experience_vertex[l.from as usize];
                e.to = r.experience_vertex[l.to as usize];
                e.offset = r.offset(k, prior);
            }
            graph.poses.extend(r.vertices.iter().map(|v| match *v {
                crate::revisit::Vertex::Experience(id) => self.experiences[id].pose,
                crate::revisit::Vertex::Offset(o) => r.offsets[o].2,
            }));
        } else {
            graph.poses.extend(self.experiences.iter().map(|e| e.pose));
        }
        graph.fixed = 0;
        let report = self.solver.solve(graph, &solver);
        let poses = std::mem::take(&mut self.graph.poses);
        if offsets {
            let mut experiences = vec![Pose2::default(); self.experiences.len()];
            for (v, q) in self.revisits.vertices.iter().zip(&poses) {
                match *v {
                    crate::revisit::Vertex::Experience(id) => experiences[id] = *q,
                    crate::revisit::Vertex::Offset(o) => self.revisits.offsets[o].2 = *q,
                }
            }
            self.store_poses(&experiences);
        } else {
            self.store_poses(&poses);
        }
        self.graph.poses = poses;
        self.estimate_yaw_rate_bias();
        let report = self.estimate_link_noise().unwrap_or(report);
        self.last_solve = Some(report);
        report
    }

    /// The links' variance factors ([`crate::noise`]; all 1 unless [`Params::estimate_link_noise`]).
    pub fn noise(&self) -> &NoiseModel {
        &self.noise
    }

    /// With [`Params::estimate_link_noise`], when the loop closures have grown enough since the last
    /// estimate ([`crate::noise::due`]): re-estimates the variance factors from the optimised map,
    /// re-weights every link and optimises again; returns that solve's report.
    fn estimate_link_noise(&mut self) -> Option<SolveReport> {
        if !(self.params.estimate_link_noise && self.odometry.closure_keeps_odometry) {
            return None;
        }
        let closures = self.links.iter().filter(|l| l.loop_closure).count();
        if !crate::noise::due(self.noise.closures, closures) {
            return None;
        }
        self.noise.closures = closures;
        let axes: Vec<f64> = self.links.iter().map(|l| l.heading_rad).collect();
        let flags: Vec<bool> = self.links.iter().map(|l| l.loop_closure).collect();
        let solver = self.params.solver();
        let c =
            crate::noise::components(&self.graph, &axes, &flags, (solver.loss, solver.dcs_phi), crate::noise::PROBES)?;
        self.noise.update(&c, &crate::noise::reference_variances(&self.params), self.params.noise_prior_dof);
        let (p, bias, noise) = (&self.params, self.yaw_rate_bias, self.noise);
        for (e, l) in self.graph.edges.iter_mut().zip(&self.links) {
            *e = link_edge(p, l, bias, &noise);
        }
        let report = self.solver.solve(&mut self.graph, &solver);
        let poses = std::mem::take(&mut self.graph.poses);
        self.store_poses(&poses);
        self.graph.poses = poses;
        self.estimate_yaw_rate_bias();
        Some(report)
    }

    /// Solves for the loop closures that the optimisations since the last converged one deferred
    /// ([`Params::defer_tolerance`]: the latest optimisation stopped before any step): one
    /// optimisation with the plain solver ([`Params::solver`]: start tolerance `function_tolerance`), so
    /// that the map is the solution of every link it has, as the end of a run needs. `None` (the map
    /// does not move) when the latest optimisation was not deferred, with the relaxation back end, and
    /// before any optimisation.
    pub fn solve_deferred(&mut self) -> Option<SolveReport> {
        if !self.last_solve.is_some_and(|r| r.stopped_at_once()) {
            return None;
        }
        Some(self.optimise_with(self.params.solver()))
    }

    /// OpenRatSLAM's `iterate()`: `exp_loops` relaxation passes over every link, in experience order.
    fn relax(&mut self) -> SolveReport {
        let start = Instant::now();
        let mut graph = self.pose_graph();
        let loss = self.params.solver().loss;
        let initial_cost = graph.cost(loss);
        let order: Vec<usize> = self.links_from.iter().flatten().copied().collect();
        relax_in_order(&mut graph.poses, &graph.edges, &order, self.params.exp_loops, self.params.exp_correction);
        self.store_poses(&graph.poses);
        let report = SolveReport {
            iterations: self.params.exp_loops,
            factorizations: 0,
            accepted: self.params.exp_loops,
            initial_cost,
            final_cost: graph.cost(loss),
            seconds: start.elapsed().as_secs_f64(),
            symbolic_seconds: 0.0,
            factor_seconds: 0.0,
            backend: Backend::Relaxation,
            termination: Termination::Passes,
            rejected_closures: 0,
        };
        self.last_solve = Some(report);
        report
    }

    /// Per link (in [`links`](Self::links) order): whether the loop closure is rejected, by the arrival
    /// test ([`Link::rejected`]) or by the robust guard at the current poses
    /// ([`rejected_closures`](crate::rejected_closures): DCS weight below 1/4). A rejected closure stays
    /// in the map and is judged again (the arrival test after every optimisation that took a new closure,
    /// the guard at every optimisation), so it comes back when later evidence agrees with it.
    pub fn rejected_links(&self) -> Vec<bool> {
        // through the revisits' offsets the closures are judged as the solver sees them
        let solver = self.params.solver();
        let kernel = if self.revisit_offsets() && self.graph.edges.len() == self.links.len() {
            crate::solve::rejected_closures(&self.graph, &solver)
        } else {
            crate::solve::rejected_closures(&self.pose_graph(), &solver)
        };
        kernel.iter().zip(&self.links).map(|(&k, l)| k || l.rejected).collect()
    }

    /// All experiences, in id order.
    pub fn experiences(&self) -> &[Experience] {
        &self.experiences
    }

    /// All links, in order of creation.
    pub fn links(&self) -> &[Link] {
        &self.links
    }

    /// The current experience (`None` before the first `CREATE_NODE`).
    pub fn current_experience(&self) -> Option<u32> {
        self.current
    }

    /// The odometry accumulators.
    pub fn accumulator(&self) -> &Accumulator {
        &self.accum
    }

    /// The robot's pose: the current experience's position plus the accumulated displacement, heading the
    /// accumulated facing, i.e. where a `CREATE_NODE` now would put the new experience.
    pub fn robot_pose(&self) -> Pose2 {
        let (bx, by) = self.odometry_base().map_or((0.0, 0.0), |c| {
            let p = self.experiences[c as usize].pose;
            (p.x, p.y)
        });
        Pose2::new(bx + self.accum.x, by + self.accum.y, angle::wrap_pi(self.accum.facing))
    }

    /// The report of the latest optimisation.
    pub fn last_solve(&self) -> Option<&SolveReport> {
        self.last_solve.as_ref()
    }

    /// The stamp of the latest action applied (`None` before the first): what a restarted node
    /// tells the attractor it has, so that only later actions are sent again.
    pub fn last_action(&self) -> Option<Stamp> {
        self.last_action
    }

    /// Warnings since the last call (ids out of lockstep, …), oldest first.
    pub fn take_warnings(&mut self) -> Vec<MapWarning> {
        std::mem::take(&mut self.warnings)
    }

    /// The correction the attractor needs (Zeng et al. §2.3): every experience's created and current pose,
    /// in id order, stamped `stamp`.
    pub fn correction(&self, stamp: Stamp) -> MapCorrection {
        MapCorrection {
            stamp,
            entries: self
                .experiences
                .iter()
                .map(|e| CorrectionEntry { id: e.id, created: e.created, optimised: e.pose })
                .collect(),
        }
    }
}

impl PartialEq for ExperienceMap {
    /// Same parameters, experiences, links, current experience, accumulators and clock.
    fn eq(&self, other: &Self) -> bool {
        self.params == other.params
            && self.experiences == other.experiences
            && self.links == other.links
            && self.current == other.current
            && self.anchor == other.anchor
            && self.accum == other.accum
            && self.clock == other.clock
            && self.last_action == other.last_action
            && self.noise == other.noise
    }
}

/// A loop closure's heading residual beyond which [`ExperienceMap::choose_winding`] looks at its winding,
/// radians.
pub(crate) const WINDING_CHECK_RAD: f64 = std::f64::consts::FRAC_PI_2;

/// The position misclosure, as a fraction of the loop's length, that tells a closed loop from an open
/// one in [`ExperienceMap::choose_winding`]: the wrapped winding must leave the loop open by more, and
/// another must close it within it, about as well as odometry closes a loop (which a wrong place's
/// closure does at no winding). On the `hard` bag the first
/// long loop (85 s, 7–8 m) closes within 0.27–0.85 m at its right winding and 5.6–7.7 m at the wrong one.
pub(crate) const WINDING_MISCLOSURE: f64 = 0.25;

/// A link as a pose-graph constraint with the yaw-rate bias `bias` taken out
/// ([`crate::calibration::calibrated_delta`]), weighted by [`Link::information_in_from_frame`] with the
/// variance factors of `noise` ([`NoiseModel::scale`], in the frame of the link's displacement); no weight
/// for a closure the arrival test [`rejected`](Link::rejected).
pub(crate) fn link_edge(p: &Params, l: &Link, bias: f64, noise: &NoiseModel) -> Edge {
    let delta = crate::calibration::calibrated_delta(l, bias);
    let information = if l.rejected {
        [[0.0; 3]; 3]
    } else {
        noise.scale(&l.information_in_from_frame(p), l.heading_rad, l.loop_closure)
    };
    Edge { from: l.from as usize, to: l.to as usize, delta, information, offset: None }
}

/// `R Ω Rᵀ`, `R` the rotation by `theta` of the `(x, y)` block: an information matrix given in a frame at
/// heading `theta` expressed in the parent frame.
pub fn rotate_information(o: &[[f64; 3]; 3], theta: f64) -> [[f64; 3]; 3] {
    let (s, c) = theta.sin_cos();
    let r = [[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]];
    let mut out = [[0.0; 3]; 3];
    for (a, row) in out.iter_mut().enumerate() {
        for (b, v) in row.iter_mut().enumerate() {
            *v = (0..3).flat_map(|k| (0..3).map(move |l| (k, l))).map(|(k, l)| r[a][k] * o[k][l] * r[b][l]).sum();
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::params::{Loss, SolverParams};
    use crate::solve::solve;
    use std::f64::consts::{FRAC_PI_2, TAU};

    fn act(kind: ActionKind, src_id: u32, dest_id: u32, relative_rad: f64) -> TopologicalAction {
        TopologicalAction { stamp: Stamp::from_secs_f64(100.0), kind, src_id, dest_id, relative_rad }
    }

    /// Feeds `steps` samples 0.1 s apart with twist `(v, ω)`, continuing from `*t`.
    fn drive(map: &mut ExperienceMap, t: &mut f64, steps: usize, v: f64, omega: f64) {
        for _ in 0..steps {
            *t += 0.1;
            map.on_odometry(&Odometry::new(Stamp::from_secs_f64(*t), v, omega));
        }
    }

    /// Odometry read from an initial heading of 0 (east).
    fn east() -> OdometryParams {
        OdometryParams { exp_initial_em_deg: 0.0, ..OdometryParams::default() }
    }

    /// Experience 0 at the origin facing 140°; 0.2 m straight, a 90° left turn on the spot, 0.1 m
    /// straight; experience 1.
    fn two_experiences() -> (ExperienceMap, f64) {
        two_experiences_with(OdometryParams::default())
    }

    fn two_experiences_with(odometry: OdometryParams) -> (ExperienceMap, f64) {
        let mut map = ExperienceMap::new(Params::default(), odometry);
        let mut t = 0.0;
        map.on_odometry(&Odometry::new(Stamp::from_secs_f64(t), 0.0, 0.0));
        assert_eq!(map.on_action(&act(ActionKind::CreateNode, 0, 0, 0.0)).unwrap(), None);
        drive(&mut map, &mut t, 10, 0.2, 0.0);
        drive(&mut map, &mut t, 10, 0.0, FRAC_PI_2);
        drive(&mut map, &mut t, 10, 0.1, 0.0);
        map.on_action(&act(ActionKind::CreateNode, 0, 1, 0.0)).unwrap();
        (map, t)
    }

    #[test]
    fn a_link_without_information_loads_and_takes_the_params_weights() {
        let json =
            r#"{"from":0,"to":1,"d":1.0,"heading_rad":0.5,"facing_rad":0.0,"delta_time_s":1.0,"loop_closure":true}"#;
        let l: Link = serde_json::from_str(json).expect("an old link loads");
        assert!(!l.has_information());
        let p = Params::default();
        assert_eq!(l.information_in_from_frame(&p), p.link_information(true));
        // Ω = diag(100 along, 1 across, 5) of a link heading 90° left: along is the from-frame's y
        let l = Link {
            heading_rad: std::f64::consts::FRAC_PI_2,
            information: [[100.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 5.0]],
            ..l
        };
        let o = l.information_in_from_frame(&p);
        assert!((o[0][0] - 1.0).abs() < 1e-9 && (o[1][1] - 100.0).abs() < 1e-9 && o[0][1].abs() < 1e-9, "{o:?}");
        assert_eq!(o[2][2], 5.0);
    }

    #[test]
    fn link_geometry_on_hand_computed_moves() {
        let (map, _) = two_experiences();
        let e = map.experiences();
        let th0 = 140f64.to_radians();
        assert_eq!(e[0].pose, Pose2::new(0.0, 0.0, th0));
        // legs of 0.2 m and 0.1 m at a right angle: d = √0.05, h = atan(0.1/0.2) to the left, facing +90°
        let l = map.links()[0];
        assert_eq!((l.from, l.to, l.loop_closure), (0, 1, false));
        assert!((l.d - 0.05f64.sqrt()).abs() < 1e-9, "{l:?}");
        assert!((l.heading_rad - 0.5f64.atan()).abs() < 1e-9, "{l:?}");
        assert!((l.facing_rad - FRAC_PI_2).abs() < 1e-9, "{l:?}");
        assert!((l.delta_time_s - 3.0).abs() < 1e-9, "{l:?}");
        let want = Pose2::new(
            0.2 * th0.cos() + 0.1 * (th0 + FRAC_PI_2).cos(),
            0.2 * th0.sin() + 0.1 * (th0 + FRAC_PI_2).sin(),
            angle::wrap_pi(th0 + FRAC_PI_2),
        );
        assert!((e[1].pose.x - want.x).abs() < 1e-9 && (e[1].pose.y - want.y).abs() < 1e-9, "{:?}", e[1]);
        assert!((e[1].pose.theta - (-130f64).to_radians()).abs() < 1e-9, "{:?}", e[1]);
        assert_eq!(e[1].created, e[1].pose);
        // the switch reset the accumulators to the new experience's heading
        assert_eq!(*map.accumulator(), Accumulator { x: 0.0, y: 0.0, facing: e[1].pose.theta, time_s: 0.0 });
        assert_eq!(map.robot_pose(), e[1].pose);
    }

    #[test]
    fn combined_turn_and_move_turns_first() {
        let mut map = ExperienceMap::new(Params::default(), east());
        map.on_odometry(&Odometry::new(Stamp::from_secs_f64(1.0), 0.0, 0.0));
        map.on_odometry(&Odometry::new(Stamp::from_secs_f64(1.5), 0.4, 1.0));
        let a = map.accumulator();
        assert!((a.facing - 0.5).abs() < 1e-12 && (a.x - 0.2 * 0.5f64.cos()).abs() < 1e-12);
        assert!((a.y - 0.2 * 0.5f64.sin()).abs() < 1e-12 && (a.time_s - 0.5).abs() < 1e-12);
        // a sample with a stamp going backwards is ignored
        map.on_odometry(&Odometry::new(Stamp::from_secs_f64(1.2), 5.0, 5.0));
        assert!((map.accumulator().facing - 0.5).abs() < 1e-12);
    }

    #[test]
    fn loop_closure_link_carries_relative_rad_and_resets_to_the_target() {
        let (mut map, mut t) = two_experiences_with(OdometryParams::openratslam());
        drive(&mut map, &mut t, 10, 0.1, 0.0);
        map.on_action(&act(ActionKind::CreateNode, 1, 2, 0.0)).unwrap();
        drive(&mut map, &mut t, 5, 0.1, 0.2);
        let facing = map.accumulator().facing;
        let th2 = map.experiences()[2].pose.theta;
        let corr = map.on_action(&act(ActionKind::CreateEdge, 2, 0, 0.3)).unwrap().expect("a correction");
        let l = *map.links().last().unwrap();
        assert_eq!((l.from, l.to, l.loop_closure), (2, 0, true));
        assert!((l.facing_rad - angle::signed_delta(th2, facing + 0.3)).abs() < 1e-12, "{l:?}");
        assert_eq!(map.current_experience(), Some(0));
        // the closure weighs its position by closure_weight_xy, the odometry links by weight_xy
        let info: Vec<[f64; 3]> = map
            .pose_graph()
            .edges
            .iter()
            .map(|e| [e.information[0][0], e.information[1][1], e.information[2][2]])
            .collect();
        assert_eq!(info, [[1.0, 1.0, 10.0], [1.0, 1.0, 10.0], [0.03, 0.03, 10.0]]);
        let th0 = map.experiences()[0].pose.theta;
        assert_eq!(*map.accumulator(), Accumulator { x: 0.0, y: 0.0, facing: angle::wrap_pi(th0 + 0.3), time_s: 0.0 });
        assert_eq!(corr.stamp, Stamp::from_secs_f64(100.0));
        assert_eq!(corr.entries.len(), 3);
        assert_eq!(corr.entries[0].optimised, corr.entries[0].created, "experience 0 is fixed");
        assert!(map.last_solve().is_some_and(|r| r.backend == Backend::HuberLm));
    }

    #[test]
    fn closure_keeping_odometry_links_from_the_anchor_with_the_measured_offset() {
        // experiences 0, 1, 2 a metre apart facing +x, then 0.5 m more: a (made-up) closure to 0
        let params = Params {
            backend: Backend::Relaxation,
            exp_loops: 0,
            closure_offset_along_m: -0.005,
            closure_sigma_along_m: 0.02,
            closure_sigma_across_m: 0.004,
            closure_sigma_theta_rad: 0.02,
            link_sigma_xy_m: 0.002,
            link_sigma_theta_rad: 0.01,
            closure_correlation_along: 0.5,
            closure_correlation_across: 0.98,
            closure_correlation_theta: 0.6,
            ..Params::default()
        };
        let mut map = ExperienceMap::new(params.clone(), east());
        let mut t = 0.0;
        map.on_odometry(&Odometry::new(Stamp::from_secs_f64(t), 0.0, 0.0));
        map.on_action(&act(ActionKind::CreateNode, 0, 0, 0.0)).unwrap();
        for id in 1..3 {
            drive(&mut map, &mut t, 10, 1.0, 0.0);
            map.on_action(&act(ActionKind::CreateNode, id - 1, id, 0.0)).unwrap();
        }
        drive(&mut map, &mut t, 5, 1.0, 0.0);
        map.on_action(&act(ActionKind::CreateEdge, 2, 0, 0.0)).unwrap();
        // the robot (0.5 m from 2) is short of the matched experience by closure_offset_along_m = −5 mm:
        // the link 2 → 0 puts 0 at 0.5 + 0.005 m ahead of 2
        let l = *map.links().last().unwrap();
        assert_eq!((l.from, l.to, l.loop_closure), (2, 0, true));
        assert!((l.d - 0.505).abs() < 1e-12 && l.heading_rad.abs() < 1e-12 && l.facing_rad.abs() < 1e-12, "{l:?}");
        // anisotropic: along the path (σ 20 mm) and across it (σ 4 mm) against an odometry link's 2 mm
        let w = params.closure_information();
        assert!((w[0][0] - 0.01).abs() < 1e-12, "{w:?}");
        assert!((w[1][1] - 0.25).abs() < 1e-12 && (w[2][2] - 10.0 * 0.25).abs() < 1e-12, "{w:?}");
        assert_eq!(l.information, w, "the robot faces along experience 2's heading");
        // the robot stays where odometry puts it, counted from experience 2; 0 is current
        assert_eq!(map.current_experience(), Some(0));
        assert!((map.robot_pose().x - 2.5).abs() < 1e-12, "{:?}", map.robot_pose());
        // the next experience is linked from 2 with the exact odometry, not from 0
        drive(&mut map, &mut t, 2, 1.0, 0.0);
        map.on_action(&act(ActionKind::CreateNode, 0, 3, 0.0)).unwrap();
        let l = *map.links().last().unwrap();
        assert_eq!((l.from, l.to, l.loop_closure), (2, 3, false));
        assert!((l.d - 0.7).abs() < 1e-12, "{l:?}");
        assert!((map.experiences()[3].pose.x - 2.7).abs() < 1e-12);
        assert_eq!(l.information, [[0.0; 3]; 3], "odometry links keep the params' weights");
        // a closure seen from a robot turned by 90° turns the information into the link's frame
        drive(&mut map, &mut t, 5, 0.0, std::f64::consts::FRAC_PI_2 / 0.5);
        map.on_action(&act(ActionKind::CreateEdge, 3, 0, 0.0)).unwrap();
        let l = *map.links().last().unwrap();
        assert_eq!((l.from, l.to), (3, 0));
        // (stored in the link's own frame, along its displacement; in the residual's frame it is the robot's
        // information turned by the robot's heading relative to experience 3). It closes onto the experience
        // the closure before did, one odometry link later: it continues that revisit, so it shares its error
        // and carries (1 − ρ)/(1 + ρ) of the information on each axis
        let w = params.closure_information_in_revisit();
        let fraction = |rho: f64| (1.0 - rho) / (1.0 + rho);
        assert!((w[0][0] - 0.01 * fraction(params.closure_correlation_along)).abs() < 1e-12, "{w:?}");
        assert!((w[1][1] - 0.25 * fraction(params.closure_correlation_across)).abs() < 1e-12, "{w:?}");
        assert!((w[2][2] - 2.5 * fraction(params.closure_correlation_theta)).abs() < 1e-12, "{w:?}");
        let from_frame = l.information_in_from_frame(&params);
        assert!(
            (from_frame[0][0] - w[1][1]).abs() < 1e-9 && (from_frame[1][1] - w[0][0]).abs() < 1e-9,
            "{from_frame:?}"
        );
        // OpenRatSLAM's closures still put the robot on the matched experience
        let mut orig = ExperienceMap::new(params, OdometryParams { closure_keeps_odometry: false, ..east() });
        orig.on_odometry(&Odometry::new(Stamp::from_secs_f64(0.0), 0.0, 0.0));
        orig.on_action(&act(ActionKind::CreateNode, 0, 0, 0.0)).unwrap();
        let mut t = 0.0;
        for id in 1..3 {
            drive(&mut orig, &mut t, 10, 1.0, 0.0);
            orig.on_action(&act(ActionKind::CreateNode, id - 1, id, 0.0)).unwrap();
        }
        drive(&mut orig, &mut t, 5, 1.0, 0.0);
        orig.on_action(&act(ActionKind::CreateEdge, 2, 0, 0.0)).unwrap();
        assert!((orig.links().last().unwrap().d - 0.5).abs() < 1e-12);
        assert_eq!(orig.robot_pose(), orig.experiences()[0].pose);
    }

    #[test]
    fn duplicate_links_are_skipped_in_either_direction_but_still_corrected() {
        let (mut map, mut t) = two_experiences();
        drive(&mut map, &mut t, 3, 0.1, 0.0);
        // 1 → 0 duplicates 0 → 1
        let corr = map.on_action(&act(ActionKind::CreateEdge, 1, 0, 0.0)).unwrap();
        assert_eq!(map.links().len(), 1);
        assert_eq!(corr.map(|c| c.entries.len()), Some(2), "a correction even when nothing moved");
        assert_eq!(map.current_experience(), Some(0));
        // 0 → 1 duplicates too
        map.on_action(&act(ActionKind::CreateEdge, 0, 1, 0.0)).unwrap();
        assert_eq!(map.links().len(), 1);
        assert!(map.take_warnings().is_empty());
    }

    #[test]
    fn ids_out_of_lockstep_are_reported_and_bad_ids_rejected() {
        let (mut map, _) = two_experiences();
        map.on_action(&act(ActionKind::CreateNode, 1, 7, 0.0)).unwrap();
        assert_eq!(map.experiences().len(), 3, "appended regardless of dest_id");
        assert_eq!(map.take_warnings(), vec![MapWarning::IdMismatch { sent: 7, appended: 2 }]);
        assert!(map.take_warnings().is_empty());
        let before = (map.experiences().to_vec(), map.links().to_vec(), map.current_experience());
        let e = map.on_action(&act(ActionKind::CreateEdge, 2, 9, 0.0)).unwrap_err();
        assert_eq!(e.to_string(), "TopologicalAction CREATE_EDGE: dest_id = 9 names no experience (the map has 3)");
        assert_eq!(before, (map.experiences().to_vec(), map.links().to_vec(), map.current_experience()));
        let empty = ExperienceMap::new(Params::default(), OdometryParams::default()).on_action(&act(
            ActionKind::SetNode,
            0,
            0,
            0.0,
        ));
        assert!(matches!(empty, Err(MapError::EmptyMap { .. })));
    }

    #[test]
    fn relaxation_backend_runs_after_every_action() {
        // the relaxation weighs every link alike, so its cost only falls when the cost does too
        let params = Params { closure_weight_xy: 1.0, ..Params::openratslam() };
        let mut map = ExperienceMap::new(params, OdometryParams::openratslam());
        map.on_odometry(&Odometry::new(Stamp::from_secs_f64(0.0), 0.0, 0.0));
        map.on_action(&act(ActionKind::CreateNode, 0, 0, 0.0)).unwrap();
        let r = map.last_solve().copied().expect("relaxed after CREATE_NODE");
        assert_eq!((r.backend, r.iterations), (Backend::Relaxation, 20));
        let mut t = 0.0;
        for id in 1..4 {
            drive(&mut map, &mut t, 10, 0.3, FRAC_PI_2);
            map.on_action(&act(ActionKind::CreateNode, id - 1, id, 0.0)).unwrap();
        }
        drive(&mut map, &mut t, 10, 0.3, FRAC_PI_2);
        let corr = map.on_action(&act(ActionKind::CreateEdge, 3, 0, 0.0)).unwrap().expect("correction");
        assert!(corr.entries[0].optimised != corr.entries[0].created, "relaxation moves experience 0 too");
        let r = map.last_solve().unwrap();
        assert!(r.final_cost < r.initial_cost, "{r:?}");
    }

    /// A circle of 60 experiences (radius 3 m) with exact odometry and its exact closure, plus one wrong
    /// loop closure claiming experiences 15 and 45 (6 m apart) are the same place.
    fn circle_with_wrong_closure() -> (PoseGraph, Vec<Pose2>) {
        let n = 60;
        let truth: Vec<Pose2> = (0..n)
            .map(|k| {
                let phi = TAU * k as f64 / n as f64;
                Pose2::new(3.0 * phi.cos(), 3.0 * phi.sin(), angle::wrap_pi(phi + FRAC_PI_2))
            })
            .collect();
        let info = Params::default().information();
        let mut edges: Vec<Edge> = (0..n)
            .map(|k| {
                let j = (k + 1) % n;
                Edge { from: k, to: j, delta: truth[k].between(&truth[j]), information: info, offset: None }
            })
            .collect();
        edges.push(Edge { from: 15, to: 45, delta: Pose2::default(), information: info, offset: None });
        (PoseGraph { poses: truth.clone(), edges, ..Default::default() }, truth)
    }

    fn max_error(a: &[Pose2], b: &[Pose2]) -> f64 {
        a.iter().zip(b).map(|(p, q)| (p.x - q.x).hypot(p.y - q.y)).fold(0.0, f64::max)
    }

    #[test]
    fn huber_keeps_one_wrong_loop_closure_from_bending_a_large_loop() {
        let (graph, truth) = circle_with_wrong_closure();
        let mut ls = graph.clone();
        solve(&mut ls, &SolverParams { loss: Loss::Trivial, dcs_phi: 0.0, ..Default::default() });
        let mut huber = graph;
        let r = solve(&mut huber, &Params::default().solver());
        let (e_ls, e_h) = (max_error(&ls.poses, &truth), max_error(&huber.poses, &truth));
        let gap = |g: &PoseGraph| (g.poses[15].x - g.poses[45].x).hypot(g.poses[15].y - g.poses[45].y);
        println!(
            "max error: least squares {e_ls:.3} m, Huber {e_h:.3} m; 15–45 gap {:.3} / {:.3} m",
            gap(&ls),
            gap(&huber)
        );
        assert!(e_ls > 1.0, "least squares folds the loop: {e_ls}");
        assert!(e_h < 0.25 * e_ls, "Huber {e_h} vs least squares {e_ls}");
        assert!(gap(&huber) > 4.0 && gap(&ls) < 3.0, "{} {}", gap(&huber), gap(&ls));
        assert!(r.final_cost <= r.initial_cost);
    }

    /// Two laps of a circle of radius 3 m, 60 experiences a lap, odometry with a small deterministic
    /// error (1 cm, 5 mrad, alternating), correct closures from every 6th experience of lap 2 to lap 1,
    /// and `wrong` gross wrong closures claiming that experiences a quarter to a half lap apart are the
    /// same place. Poses start at dead reckoning.
    fn two_laps_with_wrong_closures(wrong: usize) -> (PoseGraph, Vec<Pose2>) {
        let (per_lap, n) = (60, 120);
        let truth: Vec<Pose2> = (0..n)
            .map(|k| {
                let phi = TAU * k as f64 / per_lap as f64;
                Pose2::new(3.0 * phi.cos(), 3.0 * phi.sin(), angle::wrap_pi(phi + FRAC_PI_2))
            })
            .collect();
        let info = Params::default().information();
        let mut edges = Vec::new();
        let mut poses = vec![truth[0]];
        for k in 1..n {
            let sign = if k % 2 == 0 { 1.0 } else { -1.0 };
            let mut d = truth[k - 1].between(&truth[k]);
            d.x += 0.01 * sign;
            d.theta += 0.005 * sign + 0.002;
            let p = poses[k - 1];
            let (s, c) = p.theta.sin_cos();
            poses.push(Pose2::new(p.x + c * d.x - s * d.y, p.y + s * d.x + c * d.y, angle::wrap_pi(p.theta + d.theta)));
            edges.push(Edge { from: k - 1, to: k, delta: d, information: info, offset: None });
            if k >= per_lap && k % 6 == 0 {
                let j = k - per_lap;
                edges.push(Edge {
                    from: k,
                    to: j,
                    delta: truth[k].between(&truth[j]),
                    information: info,
                    offset: None,
                });
            }
        }
        for w in 0..wrong {
            let k = per_lap + 7 + 13 * w;
            edges.push(Edge {
                from: k,
                to: k - per_lap + 15 + 5 * w,
                delta: Pose2::default(),
                information: info,
                offset: None,
            });
        }
        (PoseGraph { poses, edges, ..Default::default() }, truth)
    }

    #[test]
    fn dcs_guard_keeps_several_gross_wrong_closures_from_bending_the_map() {
        let params = Params::default().solver();
        let (clean, truth) = two_laps_with_wrong_closures(0);
        let (graph, _) = two_laps_with_wrong_closures(3);
        assert_eq!(graph.loop_closures().iter().filter(|&&c| c).count(), 10 + 3);
        assert!(!graph.loop_closures()[..59].iter().any(|&c| c), "odometry is never guarded");
        let (mut reference, mut guarded, mut huber) = (clean, graph.clone(), graph);
        solve(&mut reference, &params);
        let r = solve(&mut guarded, &params);
        solve(&mut huber, &SolverParams { dcs_phi: 0.0, ..params });
        let rmse = |g: &PoseGraph| g.aligned_rmse(&truth);
        let (e_ref, e_g, e_h) = (rmse(&reference), rmse(&guarded), rmse(&huber));
        println!("RMSE: clean {e_ref:.4} m, 3 wrong closures with the guard {e_g:.4} m, Huber only {e_h:.4} m; {r:?}");
        assert!(e_ref < 0.05, "{e_ref}");
        assert!(e_g < 1.5 * e_ref.max(0.01), "guarded {e_g} vs clean {e_ref}");
        assert!(e_h > 5.0 * e_g, "Huber alone is bent: {e_h} vs {e_g}");
    }

    #[test]
    fn warm_start_converges_in_fewer_iterations_than_cold() {
        // the circle without the wrong closure, solved from dead reckoning with a drifting heading
        let (mut graph, _) = circle_with_wrong_closure();
        graph.edges.pop();
        for (k, e) in graph.edges.iter_mut().enumerate() {
            e.delta.theta += 0.01 * ((k % 3) as f64 - 0.5);
            e.delta.x *= 1.02;
        }
        let mut dead_reckoning = vec![Pose2::new(3.0, 0.0, FRAC_PI_2)];
        for e in &graph.edges[..graph.poses.len() - 1] {
            let p = dead_reckoning[e.from];
            let (s, c) = p.theta.sin_cos();
            dead_reckoning.push(Pose2::new(
                p.x + c * e.delta.x - s * e.delta.y,
                p.y + s * e.delta.x + c * e.delta.y,
                p.theta + e.delta.theta,
            ));
        }
        graph.poses = dead_reckoning;
        let params = Params::default().solver();
        let mut cold = graph.clone();
        let rc = solve(&mut cold, &params);
        // a new loop closure between 10 and 40 (consistent with the optimum), warm from the optimum
        let mut warm = cold.clone();
        let (pa, pb) = (cold.poses[40], cold.poses[10]);
        let (s, c) = pa.theta.sin_cos();
        let (dx, dy) = (pb.x - pa.x, pb.y - pa.y);
        let delta = Pose2::new(c * dx + s * dy + 0.05, -s * dx + c * dy, angle::wrap_pi(pb.theta - pa.theta));
        warm.edges.push(Edge { from: 40, to: 10, delta, information: Params::default().information(), offset: None });
        let mut cold2 = warm.clone();
        cold2.poses = graph.poses.clone();
        let rw = solve(&mut warm, &params);
        let rc2 = solve(&mut cold2, &params);
        println!(
            "cold {} it, warm {} it, cold with the new closure {} it",
            rc.iterations, rw.iterations, rc2.iterations
        );
        assert!(rw.iterations < rc2.iterations, "warm {rw:?} vs cold {rc2:?}");
        assert!((rw.final_cost - rc2.final_cost).abs() < 1e-3 * rc2.final_cost.max(1e-9), "{rw:?} {rc2:?}");
    }
}
