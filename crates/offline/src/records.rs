//! Run records from recorded messages: the conversions that need both the message types and
//! `cogmap-slam`'s records, shared by `cogmap evaluate --bag` and the ROS end-to-end test.
use cogmap_msgs::{cogmap::TopologicalEdge, convert};
use cogmap_slam::LinkRecord;

/// A `TopologicalEdge` (cogmap's or OpenRatSLAM's: the same fields) as a [`LinkRecord`]: the translation
/// gives `d = ‖t‖` and `heading_rad = atan2(t_y, t_x)`, the rotation's yaw `facing_rad`, the duration
/// `delta_time_s`. The message does not say whether the edge closed a loop; the caller does.
///
/// ```
/// use cogmap_msgs::cogmap::TopologicalEdge;
/// let mut e = TopologicalEdge { source_id: 3, destination_id: 4, ..Default::default() };
/// (e.transform.translation.x, e.transform.translation.y) = (0.3, 0.4);
/// e.transform.rotation.w = 1.0;
/// e.duration.sec = 2;
/// let l = cogmap_io::link_record(&e, true);
/// assert_eq!((l.from, l.to, l.loop_closure), (3, 4, true));
/// assert!((l.d - 0.5).abs() < 1e-12 && (l.heading_rad - 0.4f64.atan2(0.3)).abs() < 1e-12);
/// assert!(l.facing_rad.abs() < 1e-12 && (l.delta_time_s - 2.0).abs() < 1e-12);
/// ```
pub fn link_record(edge: &TopologicalEdge, loop_closure: bool) -> LinkRecord {
    let t = &edge.transform.translation;
    LinkRecord {
        from: edge.source_id,
        to: edge.destination_id,
        d: t.x.hypot(t.y),
        heading_rad: t.y.atan2(t.x),
        facing_rad: convert::yaw(&edge.transform.rotation),
        delta_time_s: f64::from(edge.duration.sec) + f64::from(edge.duration.nsec) * 1e-9,
        loop_closure,
    }
}
