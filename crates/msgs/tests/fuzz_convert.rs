//! Bounded fuzzing of the ROS message decoding and conversions that the bag runner and the nodes use:
//! mutated serialisations of every message cogmap reads are decoded and converted; nothing panics, and
//! what decodes converts and round-trips.
#![allow(clippy::unwrap_used)] // test code
#[path = "../../../tests/fuzz/mutate.rs"]
mod mutate;

use cogmap_core::{ActionKind, CorrectionEntry, MapCorrection, Pose2, Stamp, TopologicalAction, ViewTemplate};
use cogmap_msgs::{convert, geometry_msgs, nav_msgs, sensor_msgs, RosMessage};
use proptest::prelude::*;
use std::sync::OnceLock;

/// Serialised messages of the types cogmap reads (no length prefix, as in a bag).
fn corpus() -> &'static [Vec<u8>] {
    static CORPUS: OnceLock<Vec<Vec<u8>>> = OnceLock::new();
    CORPUS.get_or_init(|| {
        let mut odom =
            nav_msgs::Odometry { header: convert::header(Stamp(5_000_000_007), "odom"), ..Default::default() };
        odom.twist.twist.linear.x = 0.2;
        odom.twist.twist.angular.z = -0.4;
        let image = sensor_msgs::CompressedImage {
            header: convert::header(Stamp(7), "camera"),
            format: "jpeg".into(),
            data: vec![0xFF, 0xD8, 0xFF, 0xE0, 0, 16, 0xFF, 0xD9],
        };
        let mut pose = geometry_msgs::PoseStamped { header: convert::header(Stamp(9), "map"), ..Default::default() };
        pose.pose.orientation = convert::quaternion(0.7);
        let action = convert::action_msg(&TopologicalAction {
            stamp: Stamp(11),
            kind: ActionKind::CreateEdge,
            src_id: 4,
            dest_id: 2,
            relative_rad: 0.1,
        });
        let vt = convert::view_template_msg(&ViewTemplate { stamp: Stamp(13), id: 3, relative_rad: 0.0 });
        let correction = convert::correction_msg(&MapCorrection {
            stamp: Stamp(15),
            entries: (0..3)
                .map(|id| CorrectionEntry {
                    id,
                    created: Pose2::new(1.0, 2.0, 0.5),
                    optimised: Pose2::new(1.1, 2.1, 0.4),
                })
                .collect(),
        });
        vec![odom.encode(), image.encode(), pose.encode(), action.encode(), vt.encode(), correction.encode()]
    })
}

fn decode<T: RosMessage>(bytes: &[u8]) -> Option<T> {
    T::decode(bytes).ok()
}

/// Every decoder and conversion cogmap applies to a message it receives, on `bytes`.
fn exercise(bytes: &[u8]) {
    if let Some(o) = decode::<nav_msgs::Odometry>(bytes) {
        let _ = convert::odometry(&o);
    }
    if let Some(i) = decode::<sensor_msgs::CompressedImage>(bytes) {
        let _ = convert::stamp_from_ros(i.header.stamp);
    }
    if let Some(p) = decode::<geometry_msgs::PoseStamped>(bytes) {
        let pose = convert::pose_from_msg(&p.pose);
        assert!(pose.theta.is_nan() || pose.theta.abs() <= std::f64::consts::PI + 1e-12, "yaw {}", pose.theta);
    }
    if let Some(a) = decode::<cogmap_msgs::cogmap::TopologicalAction>(bytes) {
        if let Ok(a) = convert::action(&a) {
            let back = convert::action(&convert::action_msg(&a)).unwrap();
            assert_eq!((back.kind, back.src_id, back.dest_id, back.stamp), (a.kind, a.src_id, a.dest_id, a.stamp));
        }
    }
    if let Some(v) = decode::<cogmap_msgs::cogmap::ViewTemplate>(bytes) {
        let _ = convert::view_template(&v);
    }
    if let Some(c) = decode::<cogmap_msgs::cogmap::MapCorrection>(bytes) {
        let c = convert::correction(&c);
        assert_eq!(convert::correction(&convert::correction_msg(&c)).entries.len(), c.entries.len());
    }
}

proptest! {
    #![proptest_config(mutate::config(mutate::CASES))]
    #[test]
    fn mutated_messages_never_panic(seed in 0usize..6, edits in mutate::edits()) {
        exercise(&mutate::apply(&corpus()[seed], &edits));
    }

    #[test]
    fn stamps_round_trip(sec in any::<u32>(), nsec in 0u32..1_000_000_000) {
        let t = cogmap_msgs::Time { sec, nsec };
        prop_assert_eq!(convert::stamp_to_ros(convert::stamp_from_ros(t)), t);
    }
}

#[test]
fn the_corpus_decodes() {
    let c = corpus();
    assert!(decode::<nav_msgs::Odometry>(&c[0]).is_some());
    let a = decode::<cogmap_msgs::cogmap::TopologicalAction>(&c[3]).unwrap();
    assert_eq!(convert::action(&a).unwrap().src_id, 4);
    let m = decode::<cogmap_msgs::cogmap::MapCorrection>(&c[5]).unwrap();
    assert_eq!(convert::correction(&m).entries.len(), 3);
}
