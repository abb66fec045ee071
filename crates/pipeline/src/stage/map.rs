//! [`MapStage`]: the experience map fed in header-stamp order.
use super::queue::StampQueue;
use super::StageCounts;
use cogmap_core::{MapCorrection, OdomStep, Odometry, Stamp, TopologicalAction};
use cogmap_expmap::{ExperienceMap, MapError, MapWarning, Params};

/// The experience map behind the stamp-ordering rule (`docs/ARCHITECTURE.md`): an action at `t` is applied after
/// all odometry `≤ t`, once odometry with stamp `≥ t` has arrived (or on [`MapStage::flush`]), so
/// each link holds exactly the odometry between its two actions whatever the arrival order. Odometry
/// is integrated only when an action needs it, so [`ExperienceMap::robot_pose`] lags by up to one
/// action (see [`MapStage::pending_odometry`]).
///
/// ```
/// use cogmap_core::{ActionKind, Odometry, Stamp, TopologicalAction};
/// use cogmap_pipeline::MapStage;
/// let mut stage = MapStage::new(cogmap_expmap::Params::default());
/// let node = |t, id| TopologicalAction { stamp: Stamp(t), kind: ActionKind::CreateNode, src_id: 0, dest_id: id, relative_rad: 0.0 };
/// stage.push_odometry(Odometry::new(Stamp(0), 0.0, 0.0));
/// stage.push_action(node(10, 0));
/// stage.push_odometry(Odometry::new(Stamp(1_000_000_000), 0.2, 0.0));
/// stage.push_action(node(1_500_000_000, 1));
/// assert!(stage.poll().is_empty());
/// assert_eq!(stage.map().experiences().len(), 1, "the second action waits for odometry after it");
/// stage.flush();
/// assert_eq!(stage.map().experiences().len(), 2);
/// assert!((stage.map().links()[0].d - 0.2).abs() < 1e-9, "0.2 m/s for 1 s");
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
}

impl MapStage {
    /// A stage around an empty `ExperienceMap::new(params)`.
    pub fn new(params: Params) -> Self {
        Self::with_map(ExperienceMap::new(params))
    }

    /// A stage around an existing map (e.g. one loaded with [`ExperienceMap::load`]).
    pub fn with_map(map: ExperienceMap) -> Self {
        MapStage {
            map,
            odometry: StampQueue::default(),
            actions: StampQueue::default(),
            newest_odometry: None,
            last_odometry: None,
            last_action: None,
            errors: Vec::new(),
            counts: StageCounts::default(),
        }
    }

    /// Buffers one odometry sample.
    pub fn push_odometry(&mut self, o: Odometry) {
        self.counts.odometry.received += 1;
        self.newest_odometry = self.newest_odometry.max(Some(o.stamp));
        self.odometry.push(o.stamp, o);
    }

    /// Buffers one action of the attractor.
    pub fn push_action(&mut self, a: TopologicalAction) {
        self.counts.actions.received += 1;
        self.actions.push(a.stamp, a);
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

    fn step(&mut self, force: bool, out: &mut Vec<MapCorrection>) -> bool {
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
        } else if let Some((s, action)) = self.actions.pop() {
            self.counts.actions.processed += 1;
            if self.last_odometry > Some(s) {
                self.counts.actions.late += 1;
            }
            self.last_action = self.last_action.max(Some(s));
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
