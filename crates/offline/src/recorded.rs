//! A [`RunRecord`] rebuilt from a recorded ROS run — cogmap's or OpenRatSLAM's — the one builder that
//! `cogmap evaluate --bag` and the end-to-end rostest share.
//!
//! A recording holds the maps the experience map published (`TopologicalMap`), the attractor's actions
//! (`TopologicalAction`), optionally the last correction (creation-time poses) and phases, and the ground
//! truth. [`RecordedRun`] takes them in any order, in the plain `cogmap-core` form (the caller converts the
//! messages), and [`RecordedRun::finish`] scores the **last** map:
//!
//! - **Loop closures are counted from the map itself**: an edge is a loop closure unless it is the creation
//!   edge of its destination, the first edge (in the map's order) that ends at that experience (the first
//!   experience, where the run starts, has none). Both
//!   OpenRatSLAM's map and cogmap's append edges in creation order and refuse an edge along an existing link,
//!   so this is the rule both maps apply; counting CREATE_EDGE actions instead over-counts, because
//!   OpenRatSLAM sends CREATE_EDGE along links that already exist.
//! - **Every action code OpenRatSLAM defines is accepted**: NO_ACTION (0) is counted and ignored, CREATE_NODE,
//!   CREATE_EDGE and SET_NODE are kept; any other code is counted in [`RecordedReport::unknown_actions`].
//! - **A map published before the run ended** (OpenRatSLAM publishes at most every 30 s) is scored for what it
//!   has; [`RecordedReport::missing_experiences`] says how many experiences CREATE_NODE actions made that the
//!   last map lacks.
//! - An experience's creation stamp is its CREATE_NODE action's; one without (the first experience of some
//!   systems) takes the stamp of the first action that names it, and one no action names is left out and
//!   counted in [`RecordedReport::unstamped`].
//!
//! ```
//! use cogmap_core::{ActionKind, Pose2, Stamp, TopologicalAction};
//! use cogmap_offline::recorded::{MapEdge, RecordedRun};
//! let t = Stamp::from_secs_f64;
//! let mut rec = RecordedRun::default();
//! for (k, (s, d)) in [(0, 1), (1, 2), (2, 0), (2, 0)].into_iter().enumerate() {
//!     let kind = if k < 2 { 1 } else { 2 }; // two CREATE_NODE, then CREATE_EDGE twice along one link
//!     rec.push_action_code(t(k as f64 + 1.0), kind, s, d, 0.0);
//! }
//! let node = |id, x| (id, Pose2::new(x, 0.0, 0.0));
//! let edge = |from, to| MapEdge { from, to, delta: Pose2::new(1.0, 0.0, 0.0), duration_s: 1.0 };
//! rec.push_map(t(5.0), vec![node(0, 0.0), node(1, 1.0), node(2, 2.0)], vec![edge(0, 1), edge(1, 2), edge(2, 0)]);
//! let (record, report) = rec.finish().expect("a map");
//! assert_eq!(record.loop_closure_links(), 1, "the map has one loop closure");
//! assert_eq!(record.create_edge_actions(), 2, "the attractor asked for it twice");
//! assert_eq!((report.experiences, report.missing_experiences), (3, 0));
//! ```
use cogmap_core::MapCorrection;
use cogmap_core::{ActionKind, Pose2, Stamp, TopologicalAction};
use cogmap_pipeline::{Experience, GroundTruthSample, Link, NeuralFrame, PhaseRecord, RunRecord};
use std::collections::{HashMap, HashSet};
use std::fmt;

/// One edge of a recorded `TopologicalMap`: the relative pose of `to` in the frame of `from`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MapEdge {
    /// Source experience id.
    pub from: u32,
    /// Destination experience id.
    pub to: u32,
    /// Translation `(x, y)` in `from`'s frame and rotation `θ` (the message's transform).
    pub delta: Pose2,
    /// The edge's duration, seconds.
    pub duration_s: f64,
}

impl MapEdge {
    /// The edge as a map [`Link`]: `d = ‖t‖`, `heading_rad = atan2(t_y, t_x)`, `facing_rad = θ`.
    pub fn link(&self, loop_closure: bool) -> Link {
        Link {
            from: self.from,
            to: self.to,
            d: self.delta.x.hypot(self.delta.y),
            heading_rad: self.delta.y.atan2(self.delta.x),
            facing_rad: self.delta.theta,
            delta_time_s: self.duration_s,
            loop_closure,
            // A recorded map's edges carry no information matrix.
            information: [[0.0; 3]; 3],
            rejected: false,
        }
    }
}

/// What [`RecordedRun::finish`] found beside the record.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct RecordedReport {
    /// Maps in the recording (only the last is scored).
    pub maps: usize,
    /// Experiences in the last map.
    pub experiences: usize,
    /// Experiences that CREATE_NODE actions made but the last map lacks (created after it was published).
    pub missing_experiences: usize,
    /// Map experiences that no action names (no creation stamp): left out of the record.
    pub unstamped: usize,
    /// NO_ACTION (code 0) actions, ignored.
    pub no_action: usize,
    /// Actions with a code OpenRatSLAM does not define, ignored.
    pub unknown_actions: usize,
    /// The first unknown action code.
    pub first_unknown_code: Option<u32>,
}

impl fmt::Display for RecordedReport {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "last of {} maps: {} experiences", self.maps, self.experiences)?;
        if self.missing_experiences > 0 {
            write!(f, "; {} experiences created after it are not in it", self.missing_experiences)?;
        }
        if self.unstamped > 0 {
            write!(f, "; {} experiences no action names (left out)", self.unstamped)?;
        }
        if self.no_action > 0 {
            write!(f, "; {} NO_ACTION actions", self.no_action)?;
        }
        if let Some(code) = self.first_unknown_code {
            write!(f, "; {} actions with unknown codes (first: {code}) ignored", self.unknown_actions)?;
        }
        Ok(())
    }
}

/// A published map: its stamp, nodes `(id, pose)` and edges in the map's order.
type PublishedMap = (Stamp, Vec<(u32, Pose2)>, Vec<MapEdge>);

/// The parts of a recorded run, collected in any order (see the [module docs](self)).
#[derive(Debug, Clone, Default)]
pub struct RecordedRun {
    map: Option<PublishedMap>,
    maps: usize,
    actions: Vec<TopologicalAction>,
    no_action: usize,
    unknown: Vec<u32>,
    correction: Option<MapCorrection>,
    phases: Vec<PhaseRecord>,
    ground_truth: Vec<GroundTruthSample>,
    neural: Option<NeuralFrame>,
}

impl RecordedRun {
    /// A map the experience map published at `stamp`: its nodes `(id, pose)` and edges in the map's order.
    /// The map with the latest stamp is the one scored.
    pub fn push_map(&mut self, stamp: Stamp, nodes: Vec<(u32, Pose2)>, edges: Vec<MapEdge>) {
        self.maps += 1;
        if self.map.as_ref().is_none_or(|(s, _, _)| stamp >= *s) {
            self.map = Some((stamp, nodes, edges));
        }
    }

    /// An action as recorded: its wire code (0 NO_ACTION, 1 CREATE_NODE, 2 CREATE_EDGE, 3 SET_NODE; any other
    /// is counted and ignored).
    pub fn push_action_code(&mut self, stamp: Stamp, code: u32, src_id: u32, dest_id: u32, relative_rad: f64) {
        match ActionKind::from_code(code) {
            Some(kind) => self.actions.push(TopologicalAction { stamp, kind, src_id, dest_id, relative_rad }),
            None if code == 0 => self.no_action += 1,
            None => self.unknown.push(code),
        }
    }

    /// An action already converted.
    pub fn push_action(&mut self, action: TopologicalAction) {
        self.actions.push(action);
    }

    /// A correction (the latest gives the experiences' creation-time poses).
    pub fn push_correction(&mut self, correction: MapCorrection) {
        if self.correction.as_ref().is_none_or(|c| correction.stamp >= c.stamp) {
            self.correction = Some(correction);
        }
    }

    /// The attractor's stored phases (the latest message replaces earlier ones).
    pub fn set_phases(&mut self, phases: Vec<PhaseRecord>) {
        self.phases = phases;
    }

    /// A ground-truth pose.
    pub fn push_ground_truth(&mut self, sample: GroundTruthSample) {
        self.ground_truth.push(sample);
    }

    /// The grid frame the phases were made in (`None`: coherence is not computed).
    pub fn set_neural_frame(&mut self, frame: Option<NeuralFrame>) {
        self.neural = frame;
    }

    /// The checks [`crate::rundir::read_dir`] makes on a run directory, for the last map: finite poses,
    /// unique experience ids, every edge between two experiences of the map.
    ///
    /// # Errors
    /// What is wrong, naming the node or edge by its place in the map.
    pub fn check_last_map(&self) -> Result<(), String> {
        let Some((_, nodes, edges)) = &self.map else { return Ok(()) };
        let mut ids = HashSet::new();
        for (k, (id, p)) in nodes.iter().enumerate() {
            if !(p.x.is_finite() && p.y.is_finite() && p.theta.is_finite()) {
                return Err(format!("node[{k}] (id {id}) has a non-finite pose ({}, {}, {})", p.x, p.y, p.theta));
            }
            if !ids.insert(*id) {
                return Err(format!("node[{k}]: id {id} appears twice"));
            }
        }
        for (k, e) in edges.iter().enumerate() {
            for end in [e.from, e.to] {
                if !ids.contains(&end) {
                    return Err(format!(
                        "edge[{k}] {} -> {} names node {end}, which the map does not have",
                        e.from, e.to
                    ));
                }
            }
        }
        Ok(())
    }

    /// The record of the last map, and what was found beside it; `None` when the recording has no map.
    pub fn finish(mut self) -> Option<(RunRecord, RecordedReport)> {
        let (_, nodes, edges) = self.map.take()?;
        self.actions.sort_by_key(|a| a.stamp);
        let mut created_at: HashMap<u32, Stamp> = HashMap::new();
        for a in self.actions.iter().filter(|a| a.kind == ActionKind::CreateNode) {
            created_at.entry(a.dest_id).or_insert(a.stamp);
        }
        let mut named_at: HashMap<u32, Stamp> = HashMap::new();
        for a in &self.actions {
            named_at.entry(a.src_id).or_insert(a.stamp);
            named_at.entry(a.dest_id).or_insert(a.stamp);
        }
        let created_pose: HashMap<u32, Pose2> =
            self.correction.iter().flat_map(|c| c.entries.iter().map(|e| (e.id, e.created))).collect();
        let in_map: HashSet<u32> = nodes.iter().map(|(id, _)| *id).collect();
        let mut experiences: Vec<Experience> = nodes
            .iter()
            .filter_map(|&(id, pose)| {
                let stamp = created_at.get(&id).or_else(|| named_at.get(&id)).copied()?;
                Some(Experience { id, stamp, pose, created: created_pose.get(&id).copied().unwrap_or(pose) })
            })
            .collect();
        experiences.sort_by_key(|e| e.id);
        // The first experience is where the run starts: no edge creates it. Every other experience is
        // created by the first edge that enters it; an experience an edge leaves has been entered.
        let mut entered: HashSet<u32> = nodes.first().map(|(id, _)| *id).into_iter().collect();
        let links = edges
            .iter()
            .map(|e| {
                entered.insert(e.from);
                e.link(!entered.insert(e.to))
            })
            .collect();
        let report = RecordedReport {
            maps: self.maps,
            experiences: nodes.len(),
            missing_experiences: created_at.keys().filter(|id| !in_map.contains(id)).count(),
            unstamped: nodes.len() - experiences.len(),
            no_action: self.no_action,
            unknown_actions: self.unknown.len(),
            first_unknown_code: self.unknown.first().copied(),
        };
        self.ground_truth.sort_by_key(|g| g.stamp);
        let record = RunRecord {
            experiences,
            links,
            phases: self.phases,
            actions: self.actions,
            ground_truth: self.ground_truth,
            neural: self.neural,
            // The Phases message carries the first grid module only, and no closure checks.
            grid_modules: Vec::new(),
            closure_checks: Vec::new(),
        };
        Some((record, report))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn t(s: f64) -> Stamp {
        Stamp::from_secs_f64(s)
    }

    fn edge(from: u32, to: u32) -> MapEdge {
        MapEdge { from, to, delta: Pose2::new(0.1, 0.0, 0.0), duration_s: 0.5 }
    }

    /// A recording in OpenRatSLAM's style: CREATE_EDGE along existing links, a map every "30 s" that misses
    /// the experiences made after it, a NO_ACTION at the end and an unknown code.
    #[test]
    fn openratslam_style_recording() {
        let mut rec = RecordedRun::default();
        // Experience 0 has no CREATE_NODE (OpenRatSLAM makes it on the first action).
        let mut k = 0.0;
        let mut act = |rec: &mut RecordedRun, code, s, d| {
            k += 1.0;
            rec.push_action_code(t(k), code, s, d, 0.0);
        };
        for id in 1..=6 {
            act(&mut rec, 1, id - 1, id);
        }
        act(&mut rec, 2, 6, 2); // closure 6 → 2
        act(&mut rec, 2, 6, 2); // again: the map refuses it
        act(&mut rec, 2, 6, 3); // closure 6 → 3
        act(&mut rec, 1, 3, 7); // made after the last map
        act(&mut rec, 0, 0, 0); // NO_ACTION
        act(&mut rec, 9, 0, 0); // unknown
        let nodes: Vec<(u32, Pose2)> = (0..=6).map(|i| (i, Pose2::new(f64::from(i) * 0.1, 0.0, 0.0))).collect();
        let first: Vec<MapEdge> = (1..=3).map(|i| edge(i - 1, i)).collect();
        rec.push_map(t(3.5), nodes[..4].to_vec(), first);
        let mut last: Vec<MapEdge> = (1..=6).map(|i| edge(i - 1, i)).collect();
        last.extend([edge(6, 2), edge(6, 3)]);
        rec.push_map(t(9.5), nodes.clone(), last);
        let (record, report) = rec.finish().expect("a map");
        assert_eq!(record.loop_closure_links(), 2);
        assert_eq!(record.create_edge_actions(), 3);
        assert_eq!(
            record.links.iter().map(|l| l.loop_closure).collect::<Vec<_>>(),
            [false, false, false, false, false, false, true, true]
        );
        assert_eq!(
            report,
            RecordedReport {
                maps: 2,
                experiences: 7,
                missing_experiences: 1,
                unstamped: 0,
                no_action: 1,
                unknown_actions: 1,
                first_unknown_code: Some(9),
            }
        );
        assert_eq!(record.experiences.len(), 7);
        assert_eq!(record.experiences[0].stamp, t(1.0), "experience 0 takes its first action's stamp");
        let shown = report.to_string();
        assert!(
            shown.contains("1 experiences created after it") && shown.contains("unknown codes (first: 9)"),
            "{shown}"
        );
    }

    #[test]
    fn a_map_with_a_nan_pose_a_duplicate_id_or_a_dangling_edge_is_refused() {
        let nodes = |x: f64, second: u32| vec![(0, Pose2::new(0.0, 0.0, 0.0)), (second, Pose2::new(x, 0.0, 0.0))];
        let check = |nodes, edges| {
            let mut rec = RecordedRun::default();
            rec.push_map(t(1.0), nodes, edges);
            rec.check_last_map()
        };
        assert_eq!(check(nodes(1.0, 1), vec![edge(0, 1)]), Ok(()));
        let e = check(nodes(f64::NAN, 1), vec![edge(0, 1)]).unwrap_err();
        assert!(e.contains("node[1] (id 1) has a non-finite pose"), "{e}");
        let e = check(nodes(1.0, 0), vec![]).unwrap_err();
        assert!(e.contains("node[1]: id 0 appears twice"), "{e}");
        let e = check(nodes(1.0, 1), vec![edge(0, 1), edge(1, 7)]).unwrap_err();
        assert!(e.contains("edge[1] 1 -> 7 names node 7"), "{e}");
    }

    #[test]
    fn no_map_is_none() {
        let mut rec = RecordedRun::default();
        rec.push_action_code(t(1.0), 1, 0, 1, 0.0);
        assert!(rec.finish().is_none());
    }
}
