//! The three stages that the offline [`Pipeline`](crate::Pipeline) and the ROS nodes both call: one
//! handler path, so an offline run and a ROS run of the same bag give the same map (the stamp-ordering rule of `docs/ARCHITECTURE.md`).
//!
//! Each stage owns one algorithm object and buffers its inputs so that it processes them **in header
//! stamp order**, whatever order they arrive in:
//!
//! - [`ViewStage`]: image → [`ViewTemplate`](cogmap_core::ViewTemplate) (no buffering: one template per
//!   image, stamped with the image's stamp).
//! - [`AttractorStage`]: odometry + templates + corrections → actions. A template at `t` is processed
//!   once odometry with stamp `≥ t` has arrived, after all odometry `≤ t`; after a CREATE_EDGE at `t`
//!   nothing later than `t` is processed until the experience map's correction stamped `t` is in.
//! - [`MapStage`]: odometry + actions → corrections. An action at `t` is processed once odometry with
//!   stamp `≥ t` has arrived, after all odometry `≤ t`.
//!
//! Inputs of one kind are expected in stamp order (one topic, one publisher); one that arrives after
//! later inputs were processed is still processed, at once, and counted as `late`.
//!
//! ## Ending and idling
//! `poll` never guesses: a template waits for the odometry after it, and the attractor waits for its
//! correction. `flush` is for the end of the input and for a ROS node that has been idle for a while:
//! it processes everything buffered without waiting for later odometry. It still stops at a correction
//! gate raised *during* the call (the caller can deliver the correction and flush again, as the
//! offline pipeline does); a gate that was already up when `flush` was called means the correction is
//! not coming — it is dropped, counted in [`StageCounts::corrections_missed`], and processing goes on,
//! so a lost correction can never block the attractor forever. A correction that arrives after its
//! gate was dropped is still applied (counted late).
mod attractor;
mod map;
mod queue;
mod view;

pub use attractor::AttractorStage;
pub use map::MapStage;
pub use view::{ViewCounts, ViewStage, ViewTimings};

use serde::{Deserialize, Serialize};
use std::fmt;

/// What happened to one kind of input.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct InputCounts {
    /// Pushed into the stage.
    pub received: u64,
    /// Handed to the algorithm.
    pub processed: u64,
    /// Refused by the algorithm (bad odometry stamps or values, actions naming unknown experiences,
    /// correction entries for unknown experiences).
    pub rejected: u64,
    /// Processed after an input of another kind with a later stamp (arrived too late for stamp order).
    pub late: u64,
}

impl InputCounts {
    /// Inputs still buffered.
    pub fn pending(&self) -> u64 {
        self.received - self.processed
    }
}

/// Input counts of an [`AttractorStage`] or a [`MapStage`], for logs at shutdown.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct StageCounts {
    /// Odometry samples.
    pub odometry: InputCounts,
    /// View templates (attractor only).
    pub templates: InputCounts,
    /// Topological actions (received by the map; for the attractor `received` counts those emitted).
    pub actions: InputCounts,
    /// Map corrections (received by the attractor; for the map `received` counts those emitted).
    pub corrections: InputCounts,
    /// Correction gates dropped by `flush` because the correction did not come (attractor only).
    pub corrections_missed: u64,
}

impl fmt::Display for StageCounts {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let one = |f: &mut fmt::Formatter<'_>, name: &str, c: &InputCounts| {
            write!(
                f,
                "{name}: {} received, {} processed, {} rejected, {} late, {} pending",
                c.received,
                c.processed,
                c.rejected,
                c.late,
                c.pending()
            )
        };
        one(f, "odometry", &self.odometry)?;
        f.write_str("; ")?;
        one(f, "templates", &self.templates)?;
        f.write_str("; ")?;
        one(f, "actions", &self.actions)?;
        f.write_str("; ")?;
        one(f, "corrections", &self.corrections)?;
        write!(f, "; corrections missed: {}", self.corrections_missed)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use cogmap_core::{ActionKind, MapCorrection, Odometry, Stamp, ViewTemplate};

    fn s(t: f64) -> Stamp {
        Stamp::from_secs_f64(t)
    }
    fn odo(t: f64) -> Odometry {
        Odometry::new(s(t), 0.0, 0.0)
    }
    fn vt(t: f64, id: u32) -> ViewTemplate {
        ViewTemplate { stamp: s(t), id, relative_rad: 0.0 }
    }

    /// A stationary robot that sees templates 0..=11 (one experience each, all at the same phases) and
    /// then template 0 again at 1.3 s: a CREATE_EDGE back to experience 0.
    fn stage_at_loop_closure() -> (AttractorStage, Vec<cogmap_core::TopologicalAction>) {
        let mut st = AttractorStage::new(cogmap_attractor::Params::default());
        let mut actions = Vec::new();
        for k in 0..=12u32 {
            let t = 0.1 * f64::from(k) + 0.05;
            st.push_odometry(odo(t - 0.05));
            st.push_template(vt(t, if k == 12 { 0 } else { k }));
            st.push_odometry(odo(t + 0.01));
            actions.extend(st.poll());
        }
        (st, actions)
    }

    #[test]
    fn a_template_waits_for_the_odometry_after_it() {
        let mut st = AttractorStage::new(cogmap_attractor::Params::default());
        st.push_template(vt(1.0, 0));
        st.push_odometry(odo(0.5));
        assert!(st.poll().is_empty());
        assert_eq!((st.counts().odometry.processed, st.counts().templates.processed), (1, 0));
        st.push_odometry(odo(1.0)); // odometry at exactly t goes first, then the template
        let a = st.poll();
        assert_eq!(a.len(), 1);
        assert_eq!((a[0].kind, a[0].stamp), (ActionKind::CreateNode, s(1.0)));
        assert_eq!(st.counts().odometry.processed, 2);
        st.push_odometry(odo(1.5));
        assert!(st.poll().is_empty());
        assert_eq!(st.counts().odometry.processed, 2, "odometry after the last template waits for the next one");
        assert!(st.flush().is_empty());
        assert_eq!(st.counts().odometry.processed, 3, "flush integrates it");
    }

    #[test]
    fn a_correction_gates_later_inputs_and_is_applied_first() {
        let (mut st, actions) = stage_at_loop_closure();
        let edge = actions.last().copied().unwrap();
        assert_eq!(actions.len(), 13);
        assert_eq!((edge.kind, edge.src_id, edge.dest_id), (ActionKind::CreateEdge, 11, 0));
        assert_eq!(st.waiting_for_correction(), Some(edge.stamp));
        // Later inputs wait behind the gate.
        st.push_template(vt(1.4, 12));
        st.push_odometry(odo(1.45));
        assert!(st.poll().is_empty());
        assert_eq!(st.counts().templates.processed, 13);
        // A correction with another stamp does not open it.
        st.push_correction(MapCorrection { stamp: s(0.7), entries: Vec::new() });
        assert!(st.poll().is_empty());
        assert_eq!(st.counts().corrections.processed, 0);
        st.push_correction(MapCorrection { stamp: edge.stamp, entries: Vec::new() });
        let after = st.poll();
        assert_eq!(st.waiting_for_correction(), None);
        assert_eq!(st.counts().corrections.processed, 2, "the gate's correction, then the stray one");
        assert_eq!(st.counts().corrections.late, 1);
        assert_eq!(after.len(), 1, "template 12 is new: CREATE_NODE");
        assert_eq!(st.counts().templates.processed, 14);
    }

    #[test]
    fn flush_stops_at_a_new_gate_and_drops_an_old_one() {
        let mut st = AttractorStage::new(cogmap_attractor::Params::default());
        for k in 0..=12u32 {
            let t = 0.1 * f64::from(k) + 0.05;
            st.push_odometry(odo(t - 0.05));
            st.push_template(vt(t, if k == 12 { 0 } else { k }));
        }
        st.push_template(vt(1.4, 12));
        // No odometry after 1.25 s: poll leaves templates 12 (t = 1.25) and 13 waiting.
        assert_eq!(st.poll().len(), 12);
        let a = st.flush();
        assert_eq!(a.len(), 1, "the CREATE_EDGE, then flush stops at its gate");
        assert_eq!(a[0].kind, ActionKind::CreateEdge);
        assert!(st.waiting_for_correction().is_some());
        assert_eq!(st.counts().corrections_missed, 0);
        // The correction never comes: the next flush (e.g. after an idle timeout) goes on without it.
        let a = st.flush();
        assert_eq!(st.counts().corrections_missed, 1);
        assert_eq!((a.len(), st.waiting_for_correction()), (1, None));
        assert_eq!(st.pending(), (0, 0, 0));
    }

    #[test]
    fn the_map_integrates_exactly_the_odometry_before_each_action() {
        let node = |t: f64, id: u32| cogmap_core::TopologicalAction {
            stamp: s(t),
            kind: ActionKind::CreateNode,
            src_id: id.max(1) - 1,
            dest_id: id,
            relative_rad: 0.0,
        };
        // 0.1 m/s for 2 s; actions at 0.5 s and 1.5 s. Whatever the arrival order, link 0 holds 1.0 s.
        let odometry: Vec<Odometry> = (0..=20).map(|k| Odometry::new(s(0.1 * f64::from(k)), 0.1, 0.0)).collect();
        let mut links = Vec::new();
        for actions_first in [true, false] {
            let mut st = MapStage::new(cogmap_expmap::Params::default());
            if actions_first {
                st.push_action(node(0.5, 0));
                st.push_action(node(1.5, 1));
            }
            for o in &odometry {
                st.push_odometry(*o);
                st.poll();
            }
            if !actions_first {
                st.push_action(node(0.5, 0));
                st.push_action(node(1.5, 1));
            }
            st.poll();
            assert_eq!(st.map().experiences().len(), 2);
            assert_eq!(st.counts().odometry.processed, 16, "odometry up to 1.5 s");
            st.flush();
            assert_eq!(st.counts().odometry.processed, 21);
            links.push(st.map().links()[0]);
        }
        assert_eq!(links[0], links[1]);
        assert!((links[0].d - 0.1).abs() < 1e-9 && (links[0].delta_time_s - 1.0).abs() < 1e-9, "{:?}", links[0]);
    }
}
