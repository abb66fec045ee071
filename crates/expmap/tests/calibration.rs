//! The odometry's yaw-rate bias is found from loop closures and taken out of the map.
mod circle;

use circle::{SPEED, YAW_RATE};
use cogmap_core::{angle, OdometryParams};
use cogmap_expmap::{ExperienceMap, Params};

/// Three laps of a circle ([`circle::laps`]) with the yaw rate under-read by `bias` rad/s: an experience
/// every second, and from the second lap on a loop closure to the first lap's experience every fifth second.
/// Returns the map and the largest heading error of an experience against the truth, radians.
fn laps(params: Params, bias: f64) -> (ExperienceMap, f64) {
    let mut map = ExperienceMap::new(params, OdometryParams::default());
    let start = map.robot_pose().theta;
    let mut truth = vec![start];
    circle::laps(
        &mut map,
        60,
        || (SPEED, YAW_RATE - bias),
        |second| second % 5 == 0,
        |_, second, closed| {
            if !closed {
                truth.push(angle::wrap_pi(start + YAW_RATE * f64::from(second)));
            }
        },
    );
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

#[test]
fn a_first_loop_whose_heading_drifted_past_half_a_turn_is_closed_the_way_the_odometry_turned() {
    // 0.2 rad/s: 4 rad over the first 20 s lap, more than π. Wrapped, the first closure's heading says
    // 2.3 rad the other way; only the loop's shape (which winding closes it in position) tells them apart
    let bias = 0.2;
    let (map, worst) = laps(Params::default(), bias);
    let found = map.yaw_rate_bias();
    assert!((found - bias).abs() < 0.1 * bias, "estimated bias {found} rad/s, true {bias}");
    assert!(worst < 0.05, "worst heading error {worst} rad");
    assert_eq!(map.closure_windings(), 1, "the first closure only");
    // below half a turn the wrapped heading is right and nothing is turned
    let (map, worst) = laps(Params::default(), 0.1);
    assert_eq!(map.closure_windings(), 0, "bias {} worst {worst}", map.yaw_rate_bias());
}
