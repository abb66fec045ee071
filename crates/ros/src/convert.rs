//! Conversions of algorithm-crate values (which `cogmap-msgs` cannot see) into messages: pure
//! functions, tested without a roscore. Core-type conversions live in [`cogmap_msgs::convert`].
use crate::topics::{BASE_FRAME, MAP_FRAME};
use cogmap_attractor::Experience;
use cogmap_core::{Pose2, Stamp};
use cogmap_expmap::ExperienceMap;
use cogmap_msgs::convert::{header, pose_msg, quaternion, stamp_to_ros};
use cogmap_msgs::{cogmap, geometry_msgs, nav_msgs, sensor_msgs, std_msgs, tf2_msgs, visualization_msgs};

/// A row-major 8-bit grey image as `sensor_msgs/Image` (`mono8`). `data.len()` must be
/// `width·height`; a shorter buffer is padded with black, a longer one cut.
pub fn mono8(stamp: Stamp, frame: &str, width: u32, height: u32, mut data: Vec<u8>) -> sensor_msgs::Image {
    data.resize(width as usize * height as usize, 0);
    sensor_msgs::Image {
        header: header(stamp, frame),
        height,
        width,
        encoding: "mono8".into(),
        is_bigendian: 0,
        step: width,
        data,
    }
}

/// A view-cell image (`bgr8` or `mono8`) as `sensor_msgs/Image`.
pub fn view_image(stamp: Stamp, image: cogmap_view::Image) -> sensor_msgs::Image {
    let (w, h) = (image.width(), image.height());
    let (encoding, bytes) = match image.channels() {
        cogmap_view::Channels::Mono => ("mono8", 1),
        _ => ("bgr8", 3),
    };
    sensor_msgs::Image {
        header: header(stamp, ""),
        height: h,
        width: w,
        encoding: encoding.into(),
        is_bigendian: 0,
        step: w * bytes,
        data: image.into_data(),
    }
}

/// Scales each row of a `cols × rows` grey image up by `sx × sy` (nearest neighbour), for viewers.
pub fn upscale(data: &[u8], cols: usize, rows: usize, sx: usize, sy: usize) -> Vec<u8> {
    let mut out = Vec::with_capacity(cols * rows * sx * sy);
    for r in 0..rows {
        let row: Vec<u8> = data[r * cols..(r + 1) * cols].iter().flat_map(|&v| std::iter::repeat_n(v, sx)).collect();
        for _ in 0..sy {
            out.extend_from_slice(&row);
        }
    }
    out
}

/// The attractor's stored phases of every experience as `cogmap/ExperiencePhases`.
pub fn phases_msg(stamp: Stamp, experiences: &[Experience]) -> cogmap::ExperiencePhases {
    let col = |f: &dyn Fn(&Experience) -> f64| experiences.iter().map(f).collect::<Vec<f64>>();
    cogmap::ExperiencePhases {
        header: header(stamp, ""),
        id: experiences.iter().map(|e| e.id).collect(),
        hd_created: col(&|e| e.created.hd),
        grid_x_created: col(&|e| e.created.grid[0]),
        grid_y_created: col(&|e| e.created.grid[1]),
        hd_corrected: col(&|e| e.corrected.hd),
        grid_x_corrected: col(&|e| e.corrected.grid[0]),
        grid_y_corrected: col(&|e| e.corrected.grid[1]),
    }
}

/// The experience map as `cogmap/TopologicalMap` with OpenRatSLAM's fields: one node per experience
/// (pose = optimised pose), one edge per link with `transform.translation = d·(cos, sin)(heading_rad)`,
/// `transform.rotation = facing_rad` and `duration` = the link's time.
pub fn topological_map(stamp: Stamp, map: &ExperienceMap) -> cogmap::TopologicalMap {
    let node = map.experiences().iter().map(|e| cogmap::TopologicalNode { id: e.id, pose: pose_msg(&e.pose) });
    let edge = map.links().iter().enumerate().map(|(k, l)| cogmap::TopologicalEdge {
        id: k as u32,
        source_id: l.from,
        destination_id: l.to,
        duration: duration(l.delta_time_s),
        transform: geometry_msgs::Transform {
            translation: geometry_msgs::Vector3 { x: l.d * l.heading_rad.cos(), y: l.d * l.heading_rad.sin(), z: 0.0 },
            rotation: quaternion(l.facing_rad),
        },
    });
    let (node, edge): (Vec<_>, Vec<_>) = (node.collect(), edge.collect());
    cogmap::TopologicalMap {
        header: header(stamp, MAP_FRAME),
        node_count: node.len() as u32,
        node,
        edge_count: edge.len() as u32,
        edge,
    }
}

fn duration(seconds: f64) -> cogmap_msgs::Duration {
    let ns = (seconds.max(0.0) * 1e9).round() as i64;
    cogmap_msgs::Duration { sec: (ns / 1_000_000_000) as i32, nsec: (ns % 1_000_000_000) as i32 }
}

fn rgba(r: f32, g: f32, b: f32, a: f32) -> std_msgs::ColorRGBA {
    std_msgs::ColorRGBA { r, g, b, a }
}

fn point(p: &Pose2) -> geometry_msgs::Point {
    geometry_msgs::Point { x: p.x, y: p.y, z: 0.0 }
}

/// Marker namespaces of [`map_markers`], in order.
pub const MARKER_NAMESPACES: [&str; 4] = ["experiences", "links", "loop_closures", "robot"];

/// rviz markers of the map (frame `map`): experiences (blue spheres), odometry links (grey lines),
/// loop-closure links (red lines) and the robot (orange arrow).
pub fn map_markers(stamp: Stamp, map: &ExperienceMap) -> visualization_msgs::MarkerArray {
    use visualization_msgs::Marker;
    let base = |id: i32, type_: i32, scale: f64, color: std_msgs::ColorRGBA| Marker {
        header: header(stamp, MAP_FRAME),
        ns: MARKER_NAMESPACES[id as usize].into(),
        id,
        type_,
        action: Marker::ADD as i32,
        pose: pose_msg(&Pose2::default()),
        scale: geometry_msgs::Vector3 { x: scale, y: scale, z: scale },
        color,
        ..Marker::default()
    };
    let exps = map.experiences();
    let mut nodes = base(0, Marker::SPHERE_LIST as i32, 0.04, rgba(0.2, 0.45, 1.0, 1.0));
    nodes.points = exps.iter().map(|e| point(&e.pose)).collect();
    let mut links = base(1, Marker::LINE_LIST as i32, 0.01, rgba(0.75, 0.75, 0.75, 0.9));
    let mut closures = base(2, Marker::LINE_LIST as i32, 0.015, rgba(1.0, 0.15, 0.1, 1.0));
    for l in map.links() {
        let (Some(a), Some(b)) = (exps.get(l.from as usize), exps.get(l.to as usize)) else { continue };
        let target = if l.loop_closure { &mut closures } else { &mut links };
        target.points.extend([point(&a.pose), point(&b.pose)]);
    }
    let mut robot = base(3, Marker::ARROW as i32, 0.0, rgba(1.0, 0.6, 0.0, 1.0));
    robot.pose = pose_msg(&map.robot_pose());
    robot.scale = geometry_msgs::Vector3 { x: 0.25, y: 0.06, z: 0.06 };
    visualization_msgs::MarkerArray { markers: vec![nodes, links, closures, robot] }
}

/// The robot's pose in the map as `geometry_msgs/PoseStamped`.
pub fn robot_pose(stamp: Stamp, pose: &Pose2) -> geometry_msgs::PoseStamped {
    geometry_msgs::PoseStamped { header: header(stamp, MAP_FRAME), pose: pose_msg(pose) }
}

/// The robot's path through the map: the optimised poses of the experiences it visited, in order.
pub fn path(stamp: Stamp, map: &ExperienceMap, visited: &[u32]) -> nav_msgs::Path {
    let exps = map.experiences();
    let poses = visited.iter().filter_map(|&id| exps.get(id as usize)).map(|e| robot_pose(e.stamp, &e.pose));
    nav_msgs::Path { header: header(stamp, MAP_FRAME), poses: poses.collect() }
}

/// The transform `map → base_link` of the robot's pose, for `/tf`.
pub fn map_to_base(stamp: Stamp, pose: &Pose2) -> tf2_msgs::TFMessage {
    tf2_msgs::TFMessage {
        transforms: vec![geometry_msgs::TransformStamped {
            header: std_msgs::Header { seq: 0, stamp: stamp_to_ros(stamp), frame_id: MAP_FRAME.into() },
            child_frame_id: BASE_FRAME.into(),
            transform: geometry_msgs::Transform {
                translation: geometry_msgs::Vector3 { x: pose.x, y: pose.y, z: 0.0 },
                rotation: quaternion(pose.theta),
            },
        }],
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use cogmap_attractor::Phases;

    /// A square of four experiences, 1 m sides, closed by a loop-closure link 3 → 0 (the drive of
    /// [`crate::rostest::square_drive`], each action after the odometry up to its stamp).
    fn square() -> ExperienceMap {
        let mut m = ExperienceMap::new(cogmap_expmap::Params::default(), cogmap_core::OdometryParams::default());
        let (odometry, actions) = crate::rostest::square_drive(0.0, 0.0);
        let mut odometry = odometry.iter().peekable();
        for a in &actions {
            while let Some(o) = odometry.next_if(|o| o.stamp <= a.stamp) {
                m.on_odometry(o);
            }
            m.on_action(a).unwrap();
        }
        m
    }

    #[test]
    fn topological_map_has_openratslam_fields() {
        let m = square();
        let msg = topological_map(Stamp(1), &m);
        assert_eq!((msg.node_count, msg.edge_count), (4, 4));
        assert_eq!(msg.header.frame_id, "map");
        for (e, l) in msg.edge.iter().zip(m.links()) {
            let d = e.transform.translation.x.hypot(e.transform.translation.y);
            assert!((d - l.d).abs() < 1e-12);
            assert!((cogmap_msgs::convert::yaw(&e.transform.rotation) - l.facing_rad).abs() < 1e-12);
            assert_eq!((e.source_id, e.destination_id), (l.from, l.to));
        }
        assert!((msg.edge[0].duration.sec as f64 - 6.0).abs() <= 1.0, "{:?}", msg.edge[0].duration);
    }

    #[test]
    fn markers_separate_loop_closures() {
        let m = square();
        let a = map_markers(Stamp(1), &m);
        let ns: Vec<&str> = a.markers.iter().map(|m| m.ns.as_str()).collect();
        assert_eq!(ns, MARKER_NAMESPACES);
        assert_eq!(a.markers[0].points.len(), 4);
        assert_eq!(a.markers[1].points.len(), 6, "three odometry links");
        assert_eq!(a.markers[2].points.len(), 2, "one loop closure");
        assert!(a.markers.iter().all(|m| m.header.frame_id == "map"));
    }

    #[test]
    fn path_and_tf_follow_the_map() {
        let m = square();
        let p = path(Stamp(1), &m, &[0, 1, 2, 3, 0, 9]);
        assert_eq!(p.poses.len(), 5, "unknown ids are skipped");
        let tf = map_to_base(Stamp(1), &Pose2::new(1.0, 2.0, 0.5));
        assert_eq!(
            (tf.transforms[0].header.frame_id.as_str(), tf.transforms[0].child_frame_id.as_str()),
            ("map", "base_link")
        );
        assert!((cogmap_msgs::convert::yaw(&tf.transforms[0].transform.rotation) - 0.5).abs() < 1e-12);
    }

    #[test]
    fn mono8_has_a_consistent_step_and_size() {
        let m = mono8(Stamp(5), "", 4, 2, vec![1, 2, 3]);
        assert_eq!((m.width, m.height, m.step, m.data.len()), (4, 2, 4, 8));
        assert_eq!(&m.data[..4], &[1, 2, 3, 0]);
        assert_eq!(m.encoding, "mono8");
    }

    #[test]
    fn upscale_repeats_pixels() {
        assert_eq!(upscale(&[1, 2, 3, 4], 2, 2, 2, 1), vec![1, 1, 2, 2, 3, 3, 4, 4]);
        assert_eq!(upscale(&[7, 8], 2, 1, 1, 3), vec![7, 8, 7, 8, 7, 8]);
    }

    #[test]
    fn phases_keep_both_sets_in_id_order() {
        let p = |a: f64| Phases { hd: a, grid: [a + 1.0, a + 2.0] };
        let e = |id: u32| Experience {
            id,
            template_id: id,
            stamp: Stamp(id as i64),
            created: p(id as f64 * 0.1),
            corrected: p(id as f64 * 0.2),
        };
        let m = phases_msg(Stamp(9), &[e(0), e(1)]);
        assert_eq!(m.id, vec![0, 1]);
        assert_eq!(m.hd_created, vec![0.0, 0.1]);
        assert_eq!(m.grid_y_corrected, vec![2.0, 2.2]);
    }
}
