//! The experience map driven around a circle, shared by the calibration and deferral tests.
use cogmap_core::{ActionKind, Odometry, Stamp, TopologicalAction};
use cogmap_expmap::ExperienceMap;
use std::f64::consts::TAU;

/// Forward speed of the laps, m/s.
pub const SPEED: f64 = 0.2;
/// Yaw rate of the laps, rad/s: a lap in 20 s.
pub const YAW_RATE: f64 = TAU / 20.0;

/// Drives `map` for `seconds` s of laps, odometry every 0.1 s with the twist `twist()` returns (`(SPEED,
/// YAW_RATE)` is the true one): an experience every second or, from the second lap on where
/// `closes(second)`, a loop closure to the first lap's experience `second % 20`. `after(map, second,
/// closed)` runs after each second's action.
pub fn laps(
    map: &mut ExperienceMap,
    seconds: u32,
    twist: impl FnMut() -> (f64, f64),
    closes: impl Fn(u32) -> bool,
    after: impl FnMut(&ExperienceMap, u32, bool),
) {
    laps_to(map, seconds, twist, closes, |second| second % 20, after);
}

/// [`laps`] with the loop closure of second `s` made to experience `dest(s)` instead of `s % 20`.
#[allow(dead_code)] // not every test binary that includes this module uses it
pub fn laps_to(
    map: &mut ExperienceMap,
    seconds: u32,
    mut twist: impl FnMut() -> (f64, f64),
    closes: impl Fn(u32) -> bool,
    dest: impl Fn(u32) -> u32,
    mut after: impl FnMut(&ExperienceMap, u32, bool),
) {
    let mut t = 0.0;
    let stamp = |t: f64| Stamp::from_secs_f64(100.0 + t);
    let action =
        |t: f64, kind, src_id, dest_id| TopologicalAction { stamp: stamp(t), kind, src_id, dest_id, relative_rad: 0.0 };
    map.on_odometry(&Odometry::new(stamp(t), 0.0, 0.0));
    map.on_action(&action(t, ActionKind::CreateNode, 0, 0)).expect("first");
    for second in 1..=seconds {
        for _ in 0..10 {
            t += 0.1;
            let (v, omega) = twist();
            map.on_odometry(&Odometry::new(stamp(t), v, omega));
        }
        let current = map.current_experience().expect("current");
        let closed = second > 20 && closes(second);
        if closed {
            map.on_action(&action(t, ActionKind::CreateEdge, current, dest(second))).expect("closure");
        } else {
            let id = map.experiences().len() as u32;
            map.on_action(&action(t, ActionKind::CreateNode, current, id)).expect("node");
        }
        after(map, second, closed);
    }
}
