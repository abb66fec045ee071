//! [`MapStage`]: the experience map fed in header-stamp order.
use super::queue::StampQueue;
use super::StageCounts;
use cogmap_core::{ActionKind, MapCorrection, OdomStep, Odometry, Stamp, TopologicalAction};
use cogmap_expmap::{ExperienceMap, MapError, MapWarning, Params};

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
/// let mut stage = MapStage::new(cogmap_expmap::Params::default());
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
    odometry: StampQueue<Odometry>,
    actions: StampQueue<TopologicalAction>,
    newest_odometry: Option<Stamp>,
    last_odometry: Option<Stamp>,
    last_action: Option<Stamp>,
    errors: Vec<MapError>,
    counts: StageCounts,
    hold: Option<Hold>,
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
    /// A stage around an empty `ExperienceMap::new(params)`.
    pub fn new(params: Params) -> Self {
        Self::with_map(ExperienceMap::new(params))
    }

    /// A stage around an existing map (e.g. one loaded with [`ExperienceMap::load`]).
    pub fn with_map(map: ExperienceMap) -> Self {
        MapStage {
            odometry: StampQueue::default(),
            actions: StampQueue::default(),
            newest_odometry: None,
            last_odometry: None,
            last_action: map.last_action(),
            errors: Vec::new(),
            counts: StageCounts::default(),
            hold: None,
            gap_at: None,
            sync_requested: false,
            resync_on_gaps: false,
            map,
        }
    }

    /// Buffers one odometry sample.
    pub fn push_odometry(&mut self, o: Odometry) {
        self.counts.odometry.received += 1;
        self.newest_odometry = self.newest_odometry.max(Some(o.stamp));
        self.odometry.push(o.stamp, o);
    }

    /// Buffers one action of the attractor. An action the map already has (its stamp is not later
    /// than the last applied, or one with its stamp is buffered) is a replay from an attractor
    /// re-synchronising with a restarted map and is dropped, counted in
    /// [`StageCounts::duplicates`]; a replay of the last applied action when that was a CREATE_EDGE
    /// (an attractor restarted while waiting for its correction) returns that correction again.
    pub fn push_action(&mut self, a: TopologicalAction) -> Option<MapCorrection> {
        if Some(a.stamp) <= self.last_action || self.actions.contains(a.stamp) {
            self.counts.duplicates += 1;
            let last = Some(a.stamp) == self.last_action && a.kind == ActionKind::CreateEdge;
            return last.then(|| self.map.correction(a.stamp));
        }
        self.counts.actions.received += 1;
        self.actions.push(a.stamp, a);
        self.check_hold();
        None
    }

    /// Stops applying anything (inputs are still buffered) until [`MapStage::release_after`] or
    /// [`MapStage::release`]: a restarted map waits for the attractor to send again the actions
    /// it missed, which are older than the live ones, so that it applies them in stamp order.
    pub fn hold(&mut self) {
        self.hold = Some(Hold::Answer);
    }

    /// The attractor's answer: it sent again the `count` actions it emitted after the map's last
    /// ([`ExperienceMap::last_action`]), the last of them stamped `last` (`None`: it has emitted
    /// none). The hold ends once all of them are in, whatever order they arrive in (live actions
    /// may come before the replayed ones, and the answer before either).
    pub fn release_after(&mut self, last: Option<Stamp>, count: usize) {
        if self.hold.is_some() {
            self.hold = last.filter(|_| count > 0).map(|last| Hold::Actions { last, count });
            self.check_hold();
        }
    }

    /// Ends the hold whatever came (the attractor did not answer).
    pub fn release(&mut self) {
        self.hold = None;
    }

    /// `true` while [`MapStage::hold`] is in force.
    pub fn holding(&self) -> bool {
        self.hold.is_some()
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
        if let Some(Hold::Actions { last, count }) = self.hold {
            if self.actions.count_in(self.last_action, last) >= count {
                self.hold = None;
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
        self.odometry.len()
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
        if !self.map.params().closure_keeps_odometry {
            return;
        }
        let (Some(last), Some((next, odo))) = (self.map.odometry_stamp(), self.odometry.front()) else { return };
        let whole = next.seconds_since(last);
        if last < t && t < next && whole <= self.map.params().max_odometry_gap_s {
            self.map.on_odometry(&Odometry { stamp: t, ..*odo });
        }
    }

    fn step(&mut self, force: bool, out: &mut Vec<MapCorrection>) -> bool {
        if self.hold.is_some() {
            return false;
        }
        let (o, t_next) = (self.odometry.front_stamp(), self.actions.front_stamp());
        let odometry_first = match (o, t_next) {
            (Some(o), Some(t)) => o <= t,
            (Some(o), None) if force || self.last_action >= Some(o) => true,
            (None, Some(t)) if force || self.newest_odometry >= Some(t) => false,
            _ => return false,
        };
        if odometry_first {
            if let Some((s, odo)) = self.odometry.pop() {
                self.counts.odometry.processed += 1;
                if self.last_action >= Some(s) {
                    self.counts.odometry.late += 1;
                }
                if let OdomStep::Rejected(_) = self.map.on_odometry(&odo) {
                    self.counts.odometry.rejected += 1;
                }
                self.last_odometry = self.last_odometry.max(Some(s));
            }
        } else {
            if let Some((s, a)) = self.actions.front() {
                let tries = self.gap_at.filter(|g| g.0 == s).map_or(0, |g| g.1);
                if self.resync_on_gaps && tries < GAP_SYNCS && self.has_gap(a) {
                    self.gap_at = Some((s, tries + 1));
                    self.sync_requested = true;
                    self.hold = Some(Hold::Answer);
                    return false;
                }
            }
            let Some((s, action)) = self.actions.pop() else { return false };
            self.counts.actions.processed += 1;
            if self.last_odometry > Some(s) {
                self.counts.actions.late += 1;
            }
            self.last_action = self.last_action.max(Some(s));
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
        true
    }
}
