//! [`AttractorStage`]: the attractor network fed in header-stamp order.
use super::queue::{StampMerge, StampQueue, Turn};
use super::StageCounts;
use cogmap_attractor::{Attractor, Params};
use cogmap_core::{ActionKind, MapCorrection, Odometry, OdometryParams, Stamp, TopologicalAction, ViewTemplate};

/// The attractor network behind the stamp-ordering rules (`docs/ARCHITECTURE.md`) (see the [module
/// docs](crate::stage)): the attractor node and the offline pipeline both drive it.
///
/// ```
/// use cogmap_core::{Odometry, Stamp, ViewTemplate};
/// use cogmap_pipeline::AttractorStage;
/// let mut stage = AttractorStage::new(cogmap_attractor::Params::default(), cogmap_core::OdometryParams::default());
/// stage.push_template(ViewTemplate { stamp: Stamp(100), id: 0, relative_rad: 0.0 });
/// assert!(stage.poll().is_empty(), "the template waits for the odometry after it");
/// stage.push_odometry(Odometry::new(Stamp(50), 0.1, 0.0));
/// stage.push_odometry(Odometry::new(Stamp(150), 0.1, 0.0));
/// let actions = stage.poll();
/// assert_eq!(actions.len(), 1, "the first template creates experience 0");
/// assert_eq!(stage.counts().odometry.processed, 1, "odometry after the template waits for the next one");
/// ```
///
/// The stage serializes whole (serde: the network, its buffers and every action it emitted), so
/// a node can save it before publishing actions and continue exactly there after a restart.
#[derive(Debug, serde::Serialize, serde::Deserialize)]
pub struct AttractorStage {
    attractor: Attractor,
    /// Odometry and templates in stamp order; held by the correction gate: the stamp of the
    /// CREATE_EDGE whose correction the stage waits for.
    merge: StampMerge<ViewTemplate, Stamp>,
    corrections: StampQueue<MapCorrection>,
    counts: StageCounts,
    /// Every action emitted, in order: what [`AttractorStage::actions_after`] sends again.
    emitted: Vec<TopologicalAction>,
}

impl AttractorStage {
    /// A stage around `Attractor::new(params, odometry)`.
    ///
    /// # Panics
    /// If `params` fails [`Params::validate`] or `odometry` its `validate` (check them first, as
    /// [`SlamParams::validate`](crate::SlamParams::validate) does).
    pub fn new(params: Params, odometry: OdometryParams) -> Self {
        AttractorStage {
            attractor: Attractor::new(params, odometry),
            merge: StampMerge::new(None),
            corrections: StampQueue::default(),
            counts: StageCounts::default(),
            emitted: Vec::new(),
        }
    }

    /// Buffers one odometry sample.
    pub fn push_odometry(&mut self, o: Odometry) {
        self.merge.push_odometry(o, &mut self.counts.odometry);
    }

    /// Buffers one view template.
    pub fn push_template(&mut self, vt: ViewTemplate) {
        self.merge.push_event(vt.stamp, vt, &mut self.counts.templates);
    }

    /// Buffers one correction of the experience map.
    pub fn push_correction(&mut self, c: MapCorrection) {
        self.counts.corrections.received += 1;
        self.corrections.push(c.stamp, c);
    }

    /// Processes every buffered input whose turn has come, in stamp order, and returns the actions
    /// emitted. A template at `t` is processed once odometry with stamp `≥ t` has been pushed
    /// (odometry `≤ t` first); after a CREATE_EDGE at `t`, nothing later than `t` is processed until
    /// the correction stamped `t` has been pushed, which is then applied first.
    pub fn poll(&mut self) -> Vec<TopologicalAction> {
        let mut out = Vec::new();
        while self.step(false, &mut out) {}
        out
    }

    /// End of input, or a node idle for a while: processes every buffered input without waiting for
    /// later odometry. It stops at a correction gate raised during this call (push the correction and
    /// flush again); a gate already up when called is dropped and counted in
    /// [`StageCounts::corrections_missed`] (see the [module docs](crate::stage)).
    pub fn flush(&mut self) -> Vec<TopologicalAction> {
        let mut out = Vec::new();
        let gate_at_entry = self.waiting_for_correction();
        loop {
            if let Some(g) = self.waiting_for_correction() {
                if Some(g) == gate_at_entry && !self.corrections.contains(g) {
                    self.merge.release();
                    self.counts.corrections_missed += 1;
                }
            }
            if !self.step(true, &mut out) {
                break;
            }
        }
        out
    }

    /// The stamp of the CREATE_EDGE whose correction the stage is waiting for.
    pub fn waiting_for_correction(&self) -> Option<Stamp> {
        self.merge.held().copied()
    }

    /// The actions emitted after `stamp` (all of them for `None`), oldest first: what a map that
    /// restarted with its actions up to `stamp` has missed.
    pub fn actions_after(&self, stamp: Option<Stamp>) -> &[TopologicalAction] {
        let from = self.emitted.partition_point(|a| Some(a.stamp) <= stamp);
        &self.emitted[from..]
    }

    /// The attractor network.
    pub fn attractor(&self) -> &Attractor {
        &self.attractor
    }

    /// What the stage received, processed, rejected.
    pub fn counts(&self) -> &StageCounts {
        &self.counts
    }

    /// Inputs still buffered (odometry, templates, corrections).
    pub fn pending(&self) -> (usize, usize, usize) {
        let (odometry, templates) = self.merge.pending();
        (odometry, templates, self.corrections.len())
    }

    /// One input; `false` when nothing may be processed now.
    fn step(&mut self, force: bool, out: &mut Vec<TopologicalAction>) -> bool {
        if let Some(g) = self.waiting_for_correction() {
            return match self.corrections.take(g) {
                Some(c) => {
                    self.apply(&c);
                    self.merge.release();
                    true
                }
                None => false,
            };
        }
        if let Some((_, c)) = self.corrections.pop() {
            // No gate is waiting for it: its gate was dropped by `flush`.
            self.counts.corrections.late += 1;
            self.apply(&c);
            return true;
        }
        match self.merge.turn(force) {
            Turn::Wait => return false,
            Turn::Odometry => {
                self.merge.integrate_odometry(&mut self.counts.odometry, |o| self.attractor.on_odometry(o))
            }
            Turn::Event => {
                let Some((_, vt)) = self.merge.pop_event(&mut self.counts.templates) else { return false };
                if let Some(a) = self.attractor.on_view_template(&vt) {
                    self.counts.actions.received += 1;
                    self.counts.actions.processed += 1;
                    if a.kind == ActionKind::CreateEdge {
                        self.merge.hold(a.stamp);
                    }
                    self.emitted.push(a);
                    out.push(a);
                }
            }
        }
        true
    }

    fn apply(&mut self, c: &MapCorrection) {
        self.counts.corrections.processed += 1;
        let report = self.attractor.apply_correction(c);
        if report.unknown_ids + report.non_finite > 0 {
            self.counts.corrections.rejected += 1;
        }
    }
}
