//! [`MapStage`]: the experience map fed in header-stamp order.
use super::queue::{StampMerge, Turn};
use super::StageCounts;
use cogmap_core::{ActionKind, MapCorrection, Odometry, OdometryParams, Stamp, TopologicalAction};
use cogmap_expmap::{ExperienceMap, MapError, MapWarning, Params, SolveReport};

/// The experience map behind the stamp-ordering rule (`docs/ARCHITECTURE.md`): an action at `t` is applied after
/// all odometry `≤ t`, once odometry with stamp `≥ t` has arrived (or on [`MapStage::flush`]), so
/// each link holds exactly the odometry between its two actions whatever the arrival order. With
/// `closure_keeps_odometry` the odometry interval that holds `t` is integrated up to `t` first (with the twist
/// of the sample that ends it), so an experience is where the robot was at its action's stamp. Odometry is integrated only when an action needs
/// it, so [`ExperienceMap::robot_pose`] lags by up to one action (see [`MapStage::pending_odometry`]).
///
/// ```
/// use cogmap_core::{ActionKind, Odometry, Stamp, TopologicalAction};
/// use cogmap_pipeline::MapStage;
/// let mut stage = MapStage::new(cogmap_expmap::Params::default(), cogmap_core::OdometryParams::default());
/// let node = |t, id| TopologicalAction { stamp: Stamp(t), kind: ActionKind::CreateNode, src_id: 0, dest_id: id, relative_rad: 0.0 };
/// stage.push_odometry(Odometry::new(Stamp(0), 0.0, 0.0));
/// stage.push_action(node(0, 0));
/// stage.push_odometry(Odometry::new(Stamp(1_000_000_000), 0.2, 0.0));
/// stage.push_action(node(1_500_000_000, 1));
/// assert!(stage.poll().is_empty());
/// assert_eq!(stage.map().experiences().len(), 1, "the second action waits for odometry after it");
/// stage.push_odometry(Odometry::new(Stamp(2_000_000_000), 0.2, 0.0));
/// stage.poll();
/// assert_eq!(stage.map().experiences().len(), 2);
/// assert!((stage.map().links()[0].d - 0.3).abs() < 1e-9, "0.2 m/s up to the action's stamp, 1.5 s");
/// stage.flush();
/// let (robot, at) = (stage.map().robot_pose(), stage.map().experiences()[1].pose);
/// assert!(((robot.x - at.x).hypot(robot.y - at.y) - 0.1).abs() < 1e-9, "and the rest of that interval after it");
/// ```
#[derive(Debug)]
pub struct MapStage {
    map: ExperienceMap,
    /// Odometry and actions in stamp order, held while a restarted map waits for the replay.
    merge: StampMerge<TopologicalAction, Hold>,
    errors: Vec<MapError>,
    counts: StageCounts,
    /// An action that named an experience the map does not have yet (see [`MapStage::take_sync_request`]).
    /// The action at a gap and how many syncs it has asked for.
    gap_at: Option<(Stamp, u32)>,
    sync_requested: bool,
    resync_on_gaps: bool,
}

/// Syncs one action at a gap may ask for before it is applied as it is.
pub(crate) const GAP_SYNCS: u32 = 3;

/// Why a [`MapStage`] holds its input (see [`MapStage::hold`]).
#[derive(Debug, Clone, Copy, PartialEq)]
enum Hold {
    /// Until the attractor says what its last action is.
    Answer,
    /// Until the `count` actions the attractor sent again, the last stamped `last`, are in.
    Actions { last: Stamp, count: usize },
}

impl MapStage {
    /// A stage around an empty `ExperienceMap::new(params, odometry)`.
    pub fn new(params: Params, odometry: OdometryParams) -> Self {
        Self::with_map(ExperienceMap::new(params, odometry))
    }

    /// A stage around an existing map (e.g. one loaded with [`ExperienceMap::load`]).
    pub fn with_map(map: ExperienceMap) -> Self {
        MapStage {
            merge: StampMerge::new(map.last_action()),
            errors: Vec::new(),
            counts: StageCounts::default(),
            gap_at: None,
            sync_requested: false,
            resync_on_gaps: false,
            map,
        }
    }

    /// Buffers one odometry sample.
    pub fn push_odometry(&mut self, o: Odometry) {
        self.merge.push_odometry(o, &mut self.counts.odometry);
    }

    /// Buffers one action of the attractor. An action the map already has (its stamp is not later
    /// than the last applied, or one with its stamp is buffered) is a replay from an attractor
    /// re-synchronising with a restarted map and is dropped, counted in
    /// [`StageCounts::duplicates`]; a replay of the last applied action when that was a CREATE_EDGE
    /// (an attractor restarted while waiting for its correction) returns that correction again.
    pub fn push_action(&mut self, a: TopologicalAction) -> Option<MapCorrection> {
        let last_action = self.merge.last_event();
        if Some(a.stamp) <= last_action || self.merge.has_event(a.stamp) {
            self.counts.duplicates += 1;
            let last = Some(a.stamp) == last_action && a.kind == ActionKind::CreateEdge;
            return last.then(|| self.map.correction(a.stamp));
        }
        self.merge.push_event(a.stamp, a, &mut self.counts.actions);
        self.check_hold();
        None
    }

    /// Stops applying anything (inputs are still buffered) until [`MapStage::release_after`] or
    /// [`MapStage::release`]: a restarted map waits for the attractor to send again the actions
    /// it missed, which are older than the live ones, so that it applies them in stamp order.
    pub fn hold(&mut self) {
        self.merge.hold(Hold::Answer);
    }

    /// The attractor's answer: it sent again the `count` actions it emitted after the map's last
    /// ([`ExperienceMap::last_action`]), the last of them stamped `last` (`None`: it has emitted
    /// none). The hold ends once all of them are in, whatever order they arrive in (live actions
    /// may come before the replayed ones, and the answer before either).
    pub fn release_after(&mut self, last: Option<Stamp>, count: usize) {
        if self.holding() {
            self.merge.release();
            if let Some(last) = last.filter(|_| count > 0) {
                self.merge.hold(Hold::Actions { last, count });
            }
            self.check_hold();
        }
    }

    /// Ends the hold whatever came (the attractor did not answer).
    pub fn release(&mut self) {
        self.merge.release();
    }

    /// `true` while [`MapStage::hold`] is in force.
    pub fn holding(&self) -> bool {
        self.merge.held().is_some()
    }

    /// Turns on holding at a gap (off by default: the offline pipeline never loses actions). See
    /// [`MapStage::take_sync_request`].
    pub fn resync_on_gaps(&mut self, on: bool) {
        self.resync_on_gaps = on;
    }

    /// With [`MapStage::resync_on_gaps`], `true` once after the map met an action naming an experience it does not have yet (a
    /// CREATE_NODE beyond its next id, a link or SET_NODE to an unknown id): actions were lost on
    /// the way (sent before this node's subscription was connected, or while it was down). The
    /// stage then holds; the node asks the attractor for what came after
    /// [`ExperienceMap::last_action`] and calls [`MapStage::release_after`] with its answer. If the
    /// same action still has a gap after `GAP_SYNCS` (3) of them, it is applied as it is (a warning or
    /// error names it).
    pub fn take_sync_request(&mut self) -> bool {
        std::mem::take(&mut self.sync_requested)
    }

    /// Whether `a` names an experience beyond what the map has.
    fn has_gap(&self, a: &TopologicalAction) -> bool {
        let n = self.map.experiences().len() as u32;
        match a.kind {
            ActionKind::CreateNode => a.dest_id > n,
            ActionKind::CreateEdge => a.src_id >= n || a.dest_id >= n,
            ActionKind::SetNode => a.dest_id >= n,
        }
    }

    fn check_hold(&mut self) {
        if let Some(&Hold::Actions { last, count }) = self.merge.held() {
            if self.merge.events_up_to(last) >= count {
                self.merge.release();
            }
        }
    }

    /// Applies every buffered action whose turn has come (with the odometry before it) and returns
    /// the corrections for the attractor (one after every CREATE_EDGE).
    pub fn poll(&mut self) -> Vec<MapCorrection> {
        let mut out = Vec::new();
        while self.step(false, &mut out) {}
        out
    }

    /// End of input or idle: applies every buffered action and integrates every buffered odometry
    /// sample without waiting for later odometry.
    pub fn flush(&mut self) -> Vec<MapCorrection> {
        let mut out = Vec::new();
        while self.step(true, &mut out) {}
        out
    }

    /// End of the run, after the last [`flush`](Self::flush): solves for the loop closures the map
    /// deferred ([`ExperienceMap::solve_deferred`]), so that the map it ends with is the solution of
    /// every link. No correction goes to the attractor (no CREATE_EDGE asked for one). The offline
    /// pipeline calls it once everything is drained, the experience-map node at its idle flush (the end
    /// of a bag) and at shutdown.
    pub fn solve_deferred(&mut self) -> Option<SolveReport> {
        self.map.solve_deferred()
    }

    /// The experience map.
    pub fn map(&self) -> &ExperienceMap {
        &self.map
    }

    /// The map's warnings since the last call (ids out of lockstep, …).
    pub fn take_warnings(&mut self) -> Vec<MapWarning> {
        self.map.take_warnings()
    }

    /// The actions the map refused since the last call (the map is unchanged by each).
    pub fn take_errors(&mut self) -> Vec<MapError> {
        std::mem::take(&mut self.errors)
    }

    /// Odometry samples buffered until the next action (or flush).
    pub fn pending_odometry(&self) -> usize {
        self.merge.pending().0
    }

    /// What the stage received, processed, rejected.
    pub fn counts(&self) -> &StageCounts {
        &self.counts
    }

    /// Integrates the odometry interval that holds the action stamp `t` up to `t`, so that an experience's
    /// pose and a link's measurement are the robot's at the action's stamp, not at the last odometry sample
    /// before it (up to one odometry period earlier). The sample after `t` carries the twist over its whole
    /// interval; its part up to `t` is integrated now, and the rest when the sample itself is taken. Only with
    /// `closure_keeps_odometry`: OpenRatSLAM's closure model restarts the odometry at the matched experience,
    /// and the attractor, which integrates whole samples, restarts with it; splitting the sample there left the
    /// two a part of a sample apart after every closure (grid coherence vs map 0.167 → 0.382 rad on the default
    /// bag).
    fn integrate_until(&mut self, t: Stamp) {
        let odometry = self.map.odometry_params();
        if !odometry.closure_keeps_odometry {
            return;
        }
        let max_gap_s = odometry.max_odometry_gap_s;
        let (Some(last), Some(odo)) = (self.map.odometry_stamp(), self.merge.front_odometry()) else { return };
        if last < t && t < odo.stamp && odo.stamp.seconds_since(last) <= max_gap_s {
            let partial = Odometry { stamp: t, ..*odo };
            self.map.on_odometry(&partial);
        }
    }

    fn step(&mut self, force: bool, out: &mut Vec<MapCorrection>) -> bool {
        match self.merge.turn(force) {
            Turn::Wait => return false,
            Turn::Odometry => self.merge.integrate_odometry(&mut self.counts.odometry, |o| self.map.on_odometry(o)),
            Turn::Event => {
                if let Some((s, a)) = self.merge.front_event() {
                    let tries = self.gap_at.filter(|g| g.0 == s).map_or(0, |g| g.1);
                    if self.resync_on_gaps && tries < GAP_SYNCS && self.has_gap(a) {
                        self.gap_at = Some((s, tries + 1));
                        self.sync_requested = true;
                        self.merge.hold(Hold::Answer);
                        return false;
                    }
                }
                let Some((s, action)) = self.merge.pop_event(&mut self.counts.actions) else { return false };
                self.integrate_until(s);
                match self.map.on_action(&action) {
                    Ok(Some(c)) => {
                        self.counts.corrections.received += 1;
                        self.counts.corrections.processed += 1;
                        out.push(c);
                    }
                    Ok(None) => {}
                    Err(e) => {
                        self.counts.actions.rejected += 1;
                        self.errors.push(e);
                    }
                }
            }
        }
        true
    }
}
