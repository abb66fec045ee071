//! Issue #19: `cogmap evaluate --bag` on a recording in OpenRatSLAM's style — CREATE_EDGE sent again along
//! a link the map already has, a map published every "30 s" that misses the last experiences, a NO_ACTION
//! at the end and an unknown action code — counts the loop closures the last map has, says what it lacks,
//! and refuses nothing.
use cogmap_bag::{BagWriter, Compression, Stamp};
use cogmap_msgs::{cogmap, geometry_msgs, std_msgs, Duration, Time};
use std::process::Command;

const ACTIONS: &str = "/irat_red/PoseCell/TopologicalAction";
const MAP: &str = "/irat_red/ExperienceMap/Map";
const POSE: &str = "/overhead/pose";

fn time(s: f64) -> Time {
    Time { sec: s.floor() as u32, nsec: ((s - s.floor()) * 1e9).round() as u32 }
}

fn header(s: f64) -> std_msgs::Header {
    std_msgs::Header { stamp: time(s), ..Default::default() }
}

fn pose(x: f64) -> geometry_msgs::Pose {
    let mut p = geometry_msgs::Pose::default();
    p.position.x = x;
    p.orientation.w = 1.0;
    p
}

/// A map of experiences `0..n` on a line 0.1 m apart with the creation edges and the given closures.
fn map(s: f64, n: u32, closures: &[(u32, u32)]) -> cogmap::TopologicalMap {
    let node: Vec<cogmap::TopologicalNode> =
        (0..n).map(|id| cogmap::TopologicalNode { id, pose: pose(f64::from(id) * 0.1) }).collect();
    let mut edge: Vec<cogmap::TopologicalEdge> = Vec::new();
    for (k, (from, to)) in (1..n).map(|i| (i - 1, i)).chain(closures.iter().copied()).enumerate() {
        let mut e = cogmap::TopologicalEdge {
            id: k as u32,
            source_id: from,
            destination_id: to,
            duration: Duration { sec: 1, nsec: 0 },
            ..Default::default()
        };
        e.transform.translation.x = (f64::from(to) - f64::from(from)) * 0.1;
        e.transform.rotation.w = 1.0;
        edge.push(e);
    }
    cogmap::TopologicalMap { header: header(s), node_count: n, node, edge_count: edge.len() as u32, edge }
}

#[test]
fn an_openratslam_style_recording_counts_the_maps_own_loop_closures() {
    let dir = tempfile::tempdir().expect("temp dir");
    let bag = dir.path().join("ratslam.bag");
    let mut w = BagWriter::create(&bag, Compression::None).expect("bag");
    let (actions, maps, poses) = (
        w.add_connection::<cogmap::TopologicalAction>(ACTIONS).expect("connection"),
        w.add_connection::<cogmap::TopologicalMap>(MAP).expect("connection"),
        w.add_connection::<geometry_msgs::PoseStamped>(POSE).expect("connection"),
    );
    let stamp = |s: f64| Stamp::from_secs_f64(s);
    // Ground truth every 0.5 s along the line the experiences lie on (0.1 m per second).
    for k in 0..=40 {
        let s = 1.0 + f64::from(k) * 0.5;
        let p = geometry_msgs::PoseStamped { header: header(s), pose: pose((s - 1.0) * 0.1) };
        w.write(poses, stamp(s), &p).expect("write");
    }
    let act = |code: u32, src: u32, dest: u32, s: f64| cogmap::TopologicalAction {
        header: header(s),
        action: code,
        src_id: src,
        dest_id: dest,
        relative_rad: 0.0,
    };
    // CREATE_NODE 1..=8, closures 8 → 3 (twice: the map refuses the second) and 8 → 4, CREATE_NODE 9 after the
    // last map, then NO_ACTION and an unknown code.
    let mut seq: Vec<cogmap::TopologicalAction> = (1..=8).map(|i| act(1, i - 1, i, 1.0 + f64::from(i))).collect();
    seq.extend([act(2, 8, 3, 9.5), act(2, 8, 3, 9.6), act(2, 8, 4, 9.7), act(1, 4, 9, 10.0)]);
    seq.extend([act(0, 0, 0, 10.5), act(7, 0, 0, 10.6)]);
    for a in &seq {
        w.write(actions, stamp(time_of(a)), a).expect("write");
    }
    w.write(maps, stamp(5.0), &map(5.0, 5, &[])).expect("write");
    w.write(maps, stamp(9.8), &map(9.8, 9, &[(8, 3), (8, 4)])).expect("write");
    w.finish().expect("finish");

    let out = Command::new(env!("CARGO_BIN_EXE_cogmap"))
        .args(["evaluate", "--bag", bag.to_str().expect("utf-8 path")])
        .output()
        .expect("cogmap runs");
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "{stdout}\n{}", String::from_utf8_lossy(&out.stderr));
    assert!(stdout.contains("(2 loop closures)"), "the map has 2 loop closures:\n{stdout}");
    assert!(stdout.contains("3 CREATE_EDGE"), "the attractor asked 3 times:\n{stdout}");
    assert!(stdout.contains("last of 2 maps: 9 experiences; 1 experiences created after it"), "{stdout}");
    assert!(stdout.contains("1 NO_ACTION") && stdout.contains("unknown codes (first: 7)"), "{stdout}");
}

fn time_of(a: &cogmap::TopologicalAction) -> f64 {
    f64::from(a.header.stamp.sec) + f64::from(a.header.stamp.nsec) * 1e-9
}
