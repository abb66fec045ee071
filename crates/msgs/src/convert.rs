//! Message ⇄ `cogmap-core` conversions: pure functions, tested without a roscore.
//!
//! Every node and the offline commands convert through here, so a ROS run and an offline run see
//! the same numbers.
use crate::{cogmap, geometry_msgs, nav_msgs, std_msgs};
use cogmap_core::{
    ActionKind, CorrectionEntry, MapCorrection, Odometry, Pose2, Stamp, TopologicalAction, ViewTemplate,
};
use std::fmt;

/// A message whose fields do not make a valid core value.
#[derive(Debug, Clone, PartialEq)]
#[non_exhaustive]
pub enum ConvertError {
    /// `TopologicalAction.action` is not CREATE_NODE, CREATE_EDGE or SET_NODE.
    UnknownAction(u32),
}

impl fmt::Display for ConvertError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            ConvertError::UnknownAction(a) => {
                write!(f, "TopologicalAction.action = {a} is not CREATE_NODE(1), CREATE_EDGE(2) or SET_NODE(3)")
            }
        }
    }
}

impl std::error::Error for ConvertError {}

/// ROS `time` → [`Stamp`]. The one time conversion in cogmap.
pub fn stamp_from_ros(t: crate::Time) -> Stamp {
    Stamp::from_sec_nsec(t.sec, t.nsec)
}

/// [`Stamp`] → ROS `time`.
pub fn stamp_to_ros(s: Stamp) -> crate::Time {
    let (sec, nsec) = s.to_sec_nsec();
    crate::Time { sec, nsec }
}

/// A header with `stamp` and `frame_id`.
pub fn header(stamp: Stamp, frame_id: &str) -> std_msgs::Header {
    std_msgs::Header { seq: 0, stamp: stamp_to_ros(stamp), frame_id: frame_id.to_string() }
}

/// `nav_msgs/Odometry` → [`Odometry`]: only `header.stamp`, `twist.twist.linear.x` and
/// `twist.twist.angular.z` are read, as in OpenRatSLAM.
pub fn odometry(msg: &nav_msgs::Odometry) -> Odometry {
    Odometry::new(stamp_from_ros(msg.header.stamp), msg.twist.twist.linear.x, msg.twist.twist.angular.z)
}

/// `cogmap/ViewTemplate` → [`ViewTemplate`].
pub fn view_template(msg: &cogmap::ViewTemplate) -> ViewTemplate {
    ViewTemplate { stamp: stamp_from_ros(msg.header.stamp), id: msg.current_id, relative_rad: msg.relative_rad }
}

/// [`ViewTemplate`] → `cogmap/ViewTemplate`.
pub fn view_template_msg(vt: &ViewTemplate) -> cogmap::ViewTemplate {
    cogmap::ViewTemplate { header: header(vt.stamp, ""), current_id: vt.id, relative_rad: vt.relative_rad }
}

/// `cogmap/TopologicalAction` → [`TopologicalAction`].
///
/// # Errors
/// [`ConvertError::UnknownAction`] for an `action` other than 1, 2 or 3 (0 is OpenRatSLAM's
/// NO_ACTION, which it never publishes).
pub fn action(msg: &cogmap::TopologicalAction) -> Result<TopologicalAction, ConvertError> {
    let kind = ActionKind::from_code(msg.action).ok_or(ConvertError::UnknownAction(msg.action))?;
    Ok(TopologicalAction {
        stamp: stamp_from_ros(msg.header.stamp),
        kind,
        src_id: msg.src_id,
        dest_id: msg.dest_id,
        relative_rad: msg.relative_rad,
    })
}

/// [`TopologicalAction`] → `cogmap/TopologicalAction`.
pub fn action_msg(a: &TopologicalAction) -> cogmap::TopologicalAction {
    cogmap::TopologicalAction {
        header: header(a.stamp, ""),
        action: a.kind.code(),
        src_id: a.src_id,
        dest_id: a.dest_id,
        relative_rad: a.relative_rad,
    }
}

/// [`Pose2`] → `geometry_msgs/Pose2D`.
pub fn pose2d_msg(p: &Pose2) -> geometry_msgs::Pose2D {
    geometry_msgs::Pose2D { x: p.x, y: p.y, theta: p.theta }
}

/// `geometry_msgs/Pose2D` → [`Pose2`].
pub fn pose2(p: &geometry_msgs::Pose2D) -> Pose2 {
    Pose2::new(p.x, p.y, p.theta)
}

/// Planar yaw of a quaternion, `atan2(2(wz + xy), 1 − 2(y² + z²))`.
pub fn yaw(q: &geometry_msgs::Quaternion) -> f64 {
    (2.0 * (q.w * q.z + q.x * q.y)).atan2(1.0 - 2.0 * (q.y * q.y + q.z * q.z))
}

/// The quaternion of a rotation by `yaw` about z (OpenRatSLAM's packing: z = sin(θ/2), w = cos(θ/2)).
pub fn quaternion(yaw: f64) -> geometry_msgs::Quaternion {
    geometry_msgs::Quaternion { x: 0.0, y: 0.0, z: (yaw / 2.0).sin(), w: (yaw / 2.0).cos() }
}

/// A planar pose as `geometry_msgs/Pose` (z = 0).
pub fn pose_msg(p: &Pose2) -> geometry_msgs::Pose {
    geometry_msgs::Pose { position: geometry_msgs::Point { x: p.x, y: p.y, z: 0.0 }, orientation: quaternion(p.theta) }
}

/// `geometry_msgs/Pose` → planar [`Pose2`] (x, y, yaw).
pub fn pose_from_msg(p: &geometry_msgs::Pose) -> Pose2 {
    Pose2::new(p.position.x, p.position.y, yaw(&p.orientation))
}

/// `cogmap/MapCorrection` → [`MapCorrection`].
pub fn correction(msg: &cogmap::MapCorrection) -> MapCorrection {
    MapCorrection {
        stamp: stamp_from_ros(msg.header.stamp),
        entries: msg
            .experience
            .iter()
            .map(|e| CorrectionEntry { id: e.id, created: pose2(&e.created), optimised: pose2(&e.optimised) })
            .collect(),
    }
}

/// [`MapCorrection`] → `cogmap/MapCorrection` (frame `map`).
pub fn correction_msg(c: &MapCorrection) -> cogmap::MapCorrection {
    cogmap::MapCorrection {
        header: header(c.stamp, "map"),
        experience: c
            .entries
            .iter()
            .map(|e| cogmap::ExperienceCorrection {
                id: e.id,
                created: pose2d_msg(&e.created),
                optimised: pose2d_msg(&e.optimised),
            })
            .collect(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn stamps_round_trip() {
        let t = crate::Time { sec: 1_322_458_898, nsec: 999_999_999 };
        assert_eq!(stamp_to_ros(stamp_from_ros(t)), t);
    }

    #[test]
    fn odometry_reads_only_the_openratslam_fields() {
        let mut m = nav_msgs::Odometry::default();
        m.header.stamp = crate::Time { sec: 5, nsec: 500 };
        m.twist.twist.linear.x = 0.1;
        m.twist.twist.angular.z = -0.3;
        m.twist.twist.linear.y = 9.0;
        let o = odometry(&m);
        assert_eq!(o, Odometry::new(Stamp(5_000_000_500), 0.1, -0.3));
    }

    #[test]
    fn action_round_trip_and_unknown_code() {
        let a = TopologicalAction {
            stamp: Stamp(42),
            kind: ActionKind::CreateEdge,
            src_id: 3,
            dest_id: 1,
            relative_rad: 0.25,
        };
        let m = action_msg(&a);
        assert_eq!(m.action, cogmap::TopologicalAction::CREATE_EDGE as u32);
        assert_eq!(action(&m), Ok(a));
        let mut bad = m.clone();
        bad.action = 0;
        assert_eq!(action(&bad), Err(ConvertError::UnknownAction(0)));
    }

    #[test]
    fn yaw_round_trip() {
        for y in [-3.0, -1.0, 0.0, 0.5, 3.1] {
            assert!((yaw(&quaternion(y)) - y).abs() < 1e-12);
        }
    }

    #[test]
    fn correction_round_trip() {
        let c = MapCorrection {
            stamp: Stamp(7),
            entries: vec![CorrectionEntry {
                id: 2,
                created: Pose2::new(1.0, 2.0, 0.5),
                optimised: Pose2::new(1.1, 2.2, 0.4),
            }],
        };
        assert_eq!(correction(&correction_msg(&c)), c);
    }
}
