//! rostest node of `tests/experience_map.test`: drives the `experience_map` node around a 1 m
//! square with drifting odometry (CREATE_NODE at each corner, CREATE_EDGE back to experience 0) and
//! checks the Correction after the loop closure, the TopologicalMap and the MarkerArray; then kills
//! the node (`rosnode kill`), lets roslaunch respawn it, and checks that the map it loads from
//! `~map_file` has every experience and link, at the same poses.
use cogmap_core::TopologicalAction;
use cogmap_msgs::{cogmap, convert, nav_msgs, visualization_msgs};
use cogmap_ros::{
    node,
    rostest::{self, Inbox, TestReport},
};
use std::sync::mpsc;
use std::time::Duration;

enum In {
    Map(cogmap::TopologicalMap),
    Markers(visualization_msgs::MarkerArray),
    Correction(cogmap::MapCorrection),
}

fn main() {
    rostest::main("experience_map", run);
}

/// Odometry messages (20 Hz) and actions of the square ([`rostest::square_drive`]), with a drift of 0.05 rad
/// per turn, so the loop does not close by itself.
fn square() -> (Vec<nav_msgs::Odometry>, Vec<TopologicalAction>) {
    let (odometry, actions) = rostest::square_drive(1000.0, 0.05);
    let msg = |o: &cogmap_core::Odometry| {
        let mut m = nav_msgs::Odometry { header: convert::header(o.stamp, "odom"), ..Default::default() };
        (m.twist.twist.linear.x, m.twist.twist.angular.z) = (o.v, o.omega);
        m
    };
    (odometry.iter().map(msg).collect(), actions)
}

#[derive(Default)]
struct Seen {
    map: Option<cogmap::TopologicalMap>,
    markers: Option<visualization_msgs::MarkerArray>,
    corrections: Vec<cogmap_core::MapCorrection>,
}

impl Inbox for Seen {
    type Msg = In;
    fn take(&mut self, m: In) {
        match m {
            In::Map(m) => self.map = Some(m),
            In::Markers(m) => self.markers = Some(m),
            In::Correction(c) => self.corrections.push(convert::correction(&c)),
        }
    }
}

fn run(report: &mut TestReport) -> anyhow::Result<()> {
    node::init("test_experience_map");
    let topics = cogmap_ros::topics::from_param()?;
    let odom = node::publisher::<nav_msgs::Odometry>(&topics.odom())?;
    let actions = node::publisher::<cogmap::TopologicalAction>(&topics.action())?;
    let (tx, rx) = mpsc::channel();
    let map_in = node::forward(&topics.map(), &tx, In::Map)?;
    let _m = node::forward(&topics.map_marker(), &tx, In::Markers)?;
    let _c = node::forward(&topics.correction(), &tx, In::Correction)?;
    let linked = node::wait_until(Duration::from_secs(30), || {
        odom.subscriber_count() > 0 && actions.subscriber_count() > 0 && map_in.publisher_count() > 0
    });
    report.check("experience_map_connects", linked == Some(true), || "experience_map did not connect in 30 s".into());
    let (samples, acts) = square();
    let edge_stamp = acts[4].stamp;
    for m in samples {
        node::send(&odom, &topics.odom(), m);
    }
    for a in &acts {
        node::send(&actions, &topics.action(), convert::action_msg(a));
    }
    let mut seen = Seen::default();
    let closure_drawn =
        |a: &visualization_msgs::MarkerArray| a.markers.iter().any(|m| m.ns == "loop_closures" && !m.points.is_empty());
    rostest::receive_until(&rx, &mut seen, Duration::from_secs(20), |s| {
        s.map.as_ref().is_some_and(|m| m.edge_count >= 4) && s.markers.as_ref().is_some_and(closure_drawn)
    });
    let Seen { map, markers, corrections } = std::mem::take(&mut seen);
    let c = corrections.first();
    report.check(
        "correction_after_the_loop_closure",
        c.is_some_and(|c| c.stamp == edge_stamp && c.entries.len() == 4),
        || format!("corrections {corrections:?}, want one stamped {edge_stamp} with 4 entries"),
    );
    let moved = c.is_some_and(|c| {
        c.entries.iter().any(|e| (e.optimised.x - e.created.x).hypot(e.optimised.y - e.created.y) > 1e-3)
    });
    report.check("optimisation_moves_experiences", moved, || "no experience moved by the loop closure".into());
    let before = map.clone();
    report.check("publishes_the_map", before.as_ref().is_some_and(|m| m.node_count == 4 && m.edge_count == 4), || {
        format!("map {:?}", before.as_ref().map(|m| (m.node_count, m.edge_count)))
    });
    let closures = markers.as_ref().and_then(|a| a.markers.iter().find(|m| m.ns == "loop_closures"));
    report.check(
        "markers_show_the_loop_closure",
        closures.is_some_and(|m| m.points.len() == 2 && m.header.frame_id == "map"),
        || format!("loop-closure marker {:?}", closures.map(|m| (m.points.len(), m.header.frame_id.clone()))),
    );

    // Kill the node; roslaunch respawns it and it loads ~map_file.
    let killed = std::process::Command::new("rosnode").args(["kill", "/experience_map"]).output();
    report.check("rosnode_kill", killed.as_ref().is_ok_and(|o| o.status.success()), || format!("{killed:?}"));
    // The old node's last map must not count: wait until it is gone (it is respawned 3 s later).
    node::wait_until(Duration::from_secs(10), || map_in.publisher_count() == 0);
    while rx.try_recv().is_ok() {}
    rostest::receive_until(&rx, &mut seen, Duration::from_secs(20), |s| s.map.is_some());
    let map = seen.map;
    let same = match (&before, &map) {
        (Some(a), Some(b)) => {
            a.node_count == b.node_count
                && a.edge_count == b.edge_count
                && a.node.iter().zip(&b.node).all(|(x, y)| {
                    x.id == y.id
                        && (x.pose.position.x - y.pose.position.x).abs() < 1e-9
                        && (x.pose.position.y - y.pose.position.y).abs() < 1e-9
                })
        }
        _ => false,
    };
    report.check("restart_restores_every_experience", same, || {
        format!(
            "after restart {:?}, before {:?}",
            map.as_ref().map(|m| (m.node_count, m.edge_count)),
            before.as_ref().map(|m| (m.node_count, m.edge_count))
        )
    });
    Ok(())
}
