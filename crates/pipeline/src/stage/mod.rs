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
    /// Actions dropped because the map already had them: replays after a restart (map only; not
    /// counted in `actions`).
    #[serde(default)]
    pub duplicates: u64,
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
        write!(f, "; corrections missed: {}; duplicate actions: {}", self.corrections_missed, self.duplicates)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use cogmap_core::{ActionKind, MapCorrection, Odometry, Stamp, ViewTemplate};

    fn s(t: f64) -> Stamp {
        Stamp::from_secs_f64(t)
    }

    /// CREATE_NODE of experience `id` (from `id − 1`) at `t` seconds.
    fn node(t: f64, id: u32) -> cogmap_core::TopologicalAction {
        cogmap_core::TopologicalAction {
            stamp: s(t),
            kind: ActionKind::CreateNode,
            src_id: id.max(1) - 1,
            dest_id: id,
            relative_rad: 0.0,
        }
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
        let mut st = AttractorStage::new(cogmap_attractor::Params::default(), cogmap_core::OdometryParams::default());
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
        let mut st = AttractorStage::new(cogmap_attractor::Params::default(), cogmap_core::OdometryParams::default());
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
        let mut st = AttractorStage::new(cogmap_attractor::Params::default(), cogmap_core::OdometryParams::default());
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
        // 0.1 m/s for 2 s; actions at 0.5 s and 1.5 s. Whatever the arrival order, link 0 holds 1.0 s.
        let odometry: Vec<Odometry> = (0..=20).map(|k| Odometry::new(s(0.1 * f64::from(k)), 0.1, 0.0)).collect();
        let mut links = Vec::new();
        for actions_first in [true, false] {
            let mut st = MapStage::new(cogmap_expmap::Params::default(), cogmap_core::OdometryParams::default());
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

    /// A restarted map (from a file with its actions up to 0.5 s) holds its input until the
    /// attractor has sent again what it missed, whatever order live actions, replayed actions and
    /// the answer arrive in; replayed actions it has are dropped.
    #[test]
    fn a_restarted_map_holds_for_the_replay_and_drops_what_it_has() {
        let moving = |k: i32| Odometry::new(s(0.1 * f64::from(k)), 0.1, 0.0);
        let all = [node(0.2, 0), node(0.5, 1), node(0.8, 2), node(1.1, 3)];
        let mut uninterrupted = MapStage::new(cogmap_expmap::Params::default(), cogmap_core::OdometryParams::default());
        let mut first = MapStage::new(cogmap_expmap::Params::default(), cogmap_core::OdometryParams::default());
        for k in 0..=12 {
            uninterrupted.push_odometry(moving(k));
        }
        for a in all {
            uninterrupted.push_action(a);
        }
        uninterrupted.flush();
        for k in 0..=5 {
            first.push_odometry(moving(k));
        }
        first.push_action(all[0]);
        first.push_action(all[1]);
        first.poll();
        assert_eq!(first.map().last_action(), Some(s(0.5)));
        // Killed; restarted from its file.
        let dir = std::env::temp_dir().join(format!("cogmap-stage-test-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let file = dir.join("map.json");
        first.map().save(&file).unwrap();
        let loaded = cogmap_expmap::ExperienceMap::load(
            &file,
            cogmap_expmap::Params::default(),
            cogmap_core::OdometryParams::default(),
        )
        .unwrap();
        std::fs::remove_dir_all(&dir).unwrap();
        let mut restarted = MapStage::with_map(loaded);
        restarted.hold();
        for k in 5..=12 {
            restarted.push_odometry(moving(k));
        }
        // A live action, then the answer (2 actions after 0.5 s, the last at 1.1 s), then the replay.
        assert!(restarted.push_action(all[3]).is_none());
        assert!(restarted.poll().is_empty() && restarted.map().experiences().len() == 2, "held");
        restarted.release_after(Some(s(1.1)), 2);
        assert!(restarted.holding(), "0.8 s is not in yet");
        for a in all {
            assert!(restarted.push_action(a).is_none());
        }
        assert!(!restarted.holding());
        assert_eq!(restarted.counts().duplicates, 3, "0.2 and 0.5 (applied) and 1.1 (buffered)");
        restarted.flush();
        assert_eq!(restarted.take_warnings(), Vec::new(), "ids in lockstep");
        assert_eq!(restarted.map(), uninterrupted.map(), "nothing was lost while it was down: the same map");
        // An attractor that has emitted nothing releases at once.
        let mut fresh = MapStage::new(cogmap_expmap::Params::default(), cogmap_core::OdometryParams::default());
        fresh.hold();
        fresh.release_after(None, 0);
        assert!(!fresh.holding());
    }

    /// An attractor restarted while waiting for a correction gets it by replaying its CREATE_EDGE.
    #[test]
    fn a_replayed_last_create_edge_is_answered_with_its_correction() {
        let (st, actions) = stage_at_loop_closure();
        let mut map = MapStage::new(cogmap_expmap::Params::default(), cogmap_core::OdometryParams::default());
        for k in 0..=13 {
            map.push_odometry(odo(0.1 * f64::from(k)));
        }
        for a in &actions {
            assert!(map.push_action(*a).is_none());
        }
        let first = map.poll();
        assert_eq!(first.len(), 1, "the CREATE_EDGE's correction");
        // The attractor state survives a save and load (serde), and replays everything after `None`.
        let json = serde_json::to_string(&st).unwrap();
        let back: AttractorStage = serde_json::from_str(&json).unwrap();
        assert_eq!(back.waiting_for_correction(), st.waiting_for_correction());
        assert_eq!(back.actions_after(None), &actions[..]);
        assert_eq!(back.actions_after(Some(actions[11].stamp)), &actions[12..]);
        let again: Vec<MapCorrection> = back.actions_after(None).iter().filter_map(|a| map.push_action(*a)).collect();
        assert_eq!(again, first, "only the last CREATE_EDGE is answered, with the same correction");
        assert_eq!(map.counts().duplicates, 13);
    }
}
