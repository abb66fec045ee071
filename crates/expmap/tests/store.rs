//! Saving and loading the experience map: exact round trip, and clear errors for bad files that leave
//! them untouched.
#![allow(clippy::unwrap_used)] // test code: a failed unwrap is a failed test
use cogmap_core::{ActionKind, Odometry, Stamp, TopologicalAction};
use cogmap_expmap::{ExperienceMap, MapError, Params};
use std::path::Path;

/// A map with a loop closure, some odometry pending in the accumulators, and a solved correction.
fn driven_map() -> ExperienceMap {
    let mut map = ExperienceMap::new(Params::default(), cogmap_core::OdometryParams::default());
    let mut t = 10.0;
    let act = |map: &mut ExperienceMap, kind, src_id, dest_id, relative_rad| {
        map.on_action(&TopologicalAction { stamp: Stamp(src_id as i64), kind, src_id, dest_id, relative_rad })
            .expect("valid action")
    };
    map.on_odometry(&Odometry::new(Stamp::from_secs_f64(t), 0.0, 0.0));
    act(&mut map, ActionKind::CreateNode, 0, 0, 0.0);
    for id in 1..8u32 {
        for _ in 0..7 {
            t += 0.1;
            map.on_odometry(&Odometry::new(Stamp::from_secs_f64(t), 0.31, 0.9 + 0.01 * id as f64));
        }
        act(&mut map, ActionKind::CreateNode, id - 1, id, 0.0);
    }
    act(&mut map, ActionKind::CreateEdge, 7, 1, 0.05);
    for _ in 0..3 {
        t += 0.1;
        map.on_odometry(&Odometry::new(Stamp::from_secs_f64(t), 0.2, -0.3));
    }
    map
}

#[test]
fn save_then_load_gives_the_identical_map() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("map.json");
    let map = driven_map();
    assert!(map.experiences().iter().any(|e| e.pose != e.created), "the closure moved something");
    map.save(&path).unwrap();
    let loaded = ExperienceMap::load(&path, Params::default(), cogmap_core::OdometryParams::default()).unwrap();
    assert_eq!(loaded, map);
    assert_eq!(loaded.robot_pose(), map.robot_pose());
    assert_eq!(loaded.correction(Stamp(5)), map.correction(Stamp(5)));
    // no temporary file is left behind
    assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 1);
    // a restarted map continues: the same next action gives the same result
    let (mut a, mut b) = (map, loaded);
    let next =
        TopologicalAction { stamp: Stamp(99), kind: ActionKind::CreateNode, src_id: 1, dest_id: 8, relative_rad: 0.0 };
    a.on_action(&next).unwrap();
    b.on_action(&next).unwrap();
    assert_eq!(a, b);
}

fn assert_rejected_untouched(path: &Path, expect: &str) {
    let before = std::fs::read(path).unwrap();
    let err = ExperienceMap::load(path, Params::default(), cogmap_core::OdometryParams::default()).unwrap_err();
    let msg = err.to_string();
    assert!(msg.contains(&path.display().to_string()), "names the file: {msg}");
    assert!(msg.contains(expect), "{msg}");
    assert_eq!(std::fs::read(path).unwrap(), before, "file untouched");
    let again = ExperienceMap::load_or_new(path, Params::default(), cogmap_core::OdometryParams::default());
    assert!(again.is_err(), "load_or_new does not silently start over");
}

#[test]
fn a_truncated_map_file_is_rejected_with_a_clear_error() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("map.json");
    driven_map().save(&path).unwrap();
    let bytes = std::fs::read(&path).unwrap();
    std::fs::write(&path, &bytes[..bytes.len() * 2 / 3]).unwrap();
    assert_rejected_untouched(&path, "corrupt experience map file: truncated");
    assert!(matches!(
        ExperienceMap::load(&path, Params::default(), cogmap_core::OdometryParams::default()),
        Err(MapError::Corrupt { .. })
    ));
    std::fs::write(&path, b"").unwrap();
    assert_rejected_untouched(&path, "the file is empty");
}

#[test]
fn foreign_and_inconsistent_files_are_rejected() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("other.json");
    std::fs::write(&path, br#"{"format": "rviz-config", "version": 1}"#).unwrap();
    assert_rejected_untouched(&path, "not a cogmap experience map file");
    std::fs::write(&path, [0x89, b'P', b'N', b'G', 0, 0]).unwrap();
    assert_rejected_untouched(&path, "not a JSON object");
    std::fs::write(&path, br#"{"format": "cogmap-expmap", "version": 9}"#).unwrap();
    assert_rejected_untouched(&path, "format version 9");
    std::fs::write(&path, br#"{"format": "cogmap-expmap", "version": 1}"#).unwrap();
    assert_rejected_untouched(&path, "format version 1, this build reads version 2");
    // a link to an experience that does not exist: the checksum catches any edit
    driven_map().save(&path).unwrap();
    let text = std::fs::read_to_string(&path).unwrap().replacen("\"to\":1,", "\"to\":42,", 1);
    std::fs::write(&path, text).unwrap();
    assert_rejected_untouched(&path, "the file was modified or damaged");
}

#[test]
fn one_flipped_digit_fails_the_checksum() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("map.json");
    driven_map().save(&path).unwrap();
    let text = std::fs::read_to_string(&path).unwrap();
    // the first digit of the first link's length
    let at = text.find("\"d\":").unwrap() + 4;
    let mut bytes = text.into_bytes();
    bytes[at] = if bytes[at] == b'1' { b'2' } else { b'1' };
    std::fs::write(&path, &bytes).unwrap();
    assert_rejected_untouched(&path, "checksum");
}

#[test]
fn load_or_new_starts_empty_without_a_file() {
    let dir = tempfile::tempdir().unwrap();
    let map = ExperienceMap::load_or_new(
        &dir.path().join("none.json"),
        Params::default(),
        cogmap_core::OdometryParams::default(),
    )
    .unwrap();
    assert!(map.experiences().is_empty() && map.current_experience().is_none());
    let err =
        ExperienceMap::load(&dir.path().join("none.json"), Params::default(), cogmap_core::OdometryParams::default())
            .unwrap_err();
    assert!(err.to_string().contains("none.json"), "{err}");
}

/// The loop closure of `driven_map` keeps odometry (the default): the map counts odometry from an anchor
/// that is not the current experience, and the closure link carries its own information matrix. Both are
/// saved, restored, and covered by the checksum.
#[test]
fn the_closure_anchor_and_the_link_information_are_saved_under_the_checksum() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("map.json");
    let map = driven_map();
    let closure = map.links().iter().find(|l| l.loop_closure).expect("a closure link");
    assert!(closure.has_information(), "the closure carries its information: {closure:?}");
    assert_eq!(map.current_experience(), Some(1), "the closure made experience 1 current");
    map.save(&path).unwrap();
    let text = std::fs::read_to_string(&path).unwrap();
    assert!(text.contains("\"anchor\":7"), "odometry counts from experience 7, the anchor, and the file says so");
    let loaded = ExperienceMap::load(&path, Params::default(), cogmap_core::OdometryParams::default()).unwrap();
    assert_eq!(loaded, map, "anchor and information restored");
    assert_eq!(loaded.robot_pose(), map.robot_pose());
    // one digit of the closure's information matrix changed
    let info = text.find("\"loop_closure\":true,\"information\":[[").unwrap();
    let at = info + text[info..].find(|c: char| c.is_ascii_digit() && c != '0').unwrap();
    let mut bytes = text.into_bytes();
    bytes[at] = if bytes[at] == b'1' { b'2' } else { b'1' };
    std::fs::write(&path, &bytes).unwrap();
    assert_rejected_untouched(&path, "checksum");
}
