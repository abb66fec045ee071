//! The odometry's yaw-rate bias is found from loop closures and taken out of the map.
use cogmap_core::{angle, ActionKind, Odometry, OdometryParams, Stamp, TopologicalAction};
use cogmap_expmap::{ExperienceMap, Params};
use std::f64::consts::TAU;

/// Three laps of a circle (20 s a lap at 0.2 m/s) with the yaw rate under-read by `bias` rad/s: an experience
/// every second, and from the second lap on a loop closure to the first lap's experience every fifth second.
/// Returns the map and the largest heading error of an experience against the truth, radians.
fn laps(params: Params, bias: f64) -> (ExperienceMap, f64) {
    let (v, omega) = (0.2, TAU / 20.0);
    let mut map = ExperienceMap::new(params, OdometryParams::default());
    let start = map.robot_pose().theta;
    let mut t = 0.0;
    let stamp = |t: f64| Stamp::from_secs_f64(100.0 + t);
    let action =
        |t: f64, kind, src_id, dest_id| TopologicalAction { stamp: stamp(t), kind, src_id, dest_id, relative_rad: 0.0 };
    map.on_odometry(&Odometry::new(stamp(t), 0.0, 0.0));
    map.on_action(&action(t, ActionKind::CreateNode, 0, 0)).expect("first");
    let mut truth = vec![start];
    for second in 1..=60u32 {
        for _ in 0..10 {
            t += 0.1;
            map.on_odometry(&Odometry::new(stamp(t), v, omega - bias));
        }
        let current = map.current_experience().expect("current");
        if second > 20 && second % 5 == 0 {
            map.on_action(&action(t, ActionKind::CreateEdge, current, second % 20)).expect("closure");
        } else {
            let id = map.experiences().len() as u32;
            map.on_action(&action(t, ActionKind::CreateNode, current, id)).expect("node");
            truth.push(angle::wrap_pi(start + omega * f64::from(second)));
        }
    }
    let errors = map.experiences().iter().zip(&truth).map(|(e, &th)| angle::wrap_pi(e.pose.theta - th).abs());
    let worst = errors.fold(0.0, f64::max);
    (map, worst)
}

#[test]
fn loop_closures_reveal_the_yaw_rate_bias_and_the_map_loses_it() {
    let bias = 0.01; // 0.57°/s: 0.2 rad a lap
    let (map, calibrated) = laps(Params::default(), bias);
    let found = map.yaw_rate_bias();
    assert!((found - bias).abs() < 0.2 * bias, "estimated bias {found} rad/s, true {bias}");
    let (plain, uncalibrated) = laps(Params { calibrate_yaw_rate_bias: false, ..Params::default() }, bias);
    assert_eq!(plain.yaw_rate_bias(), 0.0);
    assert!(calibrated < 0.5 * uncalibrated, "worst heading error {calibrated} rad calibrated, {uncalibrated} not");
    // without a bias there is nothing to find
    let (clean, _) = laps(Params::default(), 0.0);
    assert!(clean.yaw_rate_bias().abs() < 0.05 * bias, "{}", clean.yaw_rate_bias());
}
