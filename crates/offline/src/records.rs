//! Recorded messages into a [`RecordedRun`]: the conversions that need both the message types and the
//! run record, shared by `cogmap evaluate --bag` and the ROS end-to-end test.
use crate::recorded::{MapEdge, RecordedRun};
use cogmap_msgs::{cogmap, convert};
use cogmap_pipeline::PhaseRecord;

/// A `TopologicalEdge` (cogmap's or OpenRatSLAM's: the same fields) as a [`MapEdge`].
///
/// ```
/// use cogmap_msgs::cogmap::TopologicalEdge;
/// let mut e = TopologicalEdge { source_id: 3, destination_id: 4, ..Default::default() };
/// (e.transform.translation.x, e.transform.translation.y) = (0.3, 0.4);
/// e.transform.rotation.w = 1.0;
/// e.duration.sec = 2;
/// let l = cogmap_offline::map_edge(&e).link(true);
/// assert_eq!((l.from, l.to, l.loop_closure), (3, 4, true));
/// assert!((l.d - 0.5).abs() < 1e-12 && (l.heading_rad - 0.4f64.atan2(0.3)).abs() < 1e-12);
/// assert!(l.facing_rad.abs() < 1e-12 && (l.delta_time_s - 2.0).abs() < 1e-12);
/// ```
pub fn map_edge(edge: &cogmap::TopologicalEdge) -> MapEdge {
    let t = &edge.transform.translation;
    MapEdge {
        from: edge.source_id,
        to: edge.destination_id,
        delta: cogmap_core::Pose2::new(t.x, t.y, convert::yaw(&edge.transform.rotation)),
        duration_s: f64::from(edge.duration.sec) + f64::from(edge.duration.nsec) * 1e-9,
    }
}

impl RecordedRun {
    /// A `TopologicalMap` message (see [`RecordedRun::push_map`]).
    pub fn push_map_msg(&mut self, map: &cogmap::TopologicalMap) {
        let nodes = map.node.iter().map(|n| (n.id, convert::pose_from_msg(&n.pose))).collect();
        let edges = map.edge.iter().map(map_edge).collect();
        self.push_map(convert::stamp_from_ros(map.header.stamp), nodes, edges);
    }

    /// A `TopologicalAction` message, whatever its code (see [`RecordedRun::push_action_code`]).
    pub fn push_action_msg(&mut self, a: &cogmap::TopologicalAction) {
        self.push_action_code(convert::stamp_from_ros(a.header.stamp), a.action, a.src_id, a.dest_id, a.relative_rad);
    }

    /// An `ExperiencePhases` message (see [`RecordedRun::set_phases`]); entries whose arrays are short are
    /// dropped.
    pub fn set_phases_msg(&mut self, p: &cogmap::ExperiencePhases) {
        let phases = (0..p.id.len())
            .filter_map(|i| {
                Some(PhaseRecord {
                    id: p.id[i],
                    hd_created: *p.hd_created.get(i)?,
                    grid_created: [*p.grid_x_created.get(i)?, *p.grid_y_created.get(i)?],
                    hd_corrected: *p.hd_corrected.get(i)?,
                    grid_corrected: [*p.grid_x_corrected.get(i)?, *p.grid_y_corrected.get(i)?],
                    // the message carries the first grid module only
                    modules: Vec::new(),
                })
            })
            .collect();
        self.set_phases(phases);
    }
}
