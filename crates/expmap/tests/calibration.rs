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

/// The twist of a lap of a rounded rectangle in 20 s, as long as the circle's: 6 s straight, a quarter turn
/// in 1 s, 2 s straight, a quarter turn, and again, with the yaw rate under-read by `bias` rad/s. Unlike a
/// circle or a square, whose loops close in position at more than one winding (their headings have too few
/// harmonics), a lap of it closes at one winding only.
fn rectangle(bias: f64) -> impl FnMut() -> (f64, f64) {
    let mut step = 0u32;
    move || {
        let p = step % 100;
        step += 1;
        let turning = (60..70).contains(&p) || p >= 90;
        (SPEED, if turning { std::f64::consts::FRAC_PI_2 } else { 0.0 } - bias)
    }
}

/// Laps of [`rectangle`] for `seconds`, the loop closures of the seconds `closes` picks made to `dest`; returns
/// the map and, after the first closure, how many closures the map had turned.
fn rectangle_laps(
    bias: f64,
    closes: impl Fn(u32) -> bool,
    dest: impl Fn(u32) -> u32,
) -> (ExperienceMap, Option<usize>) {
    let mut map = ExperienceMap::new(Params::default(), OdometryParams::default());
    let mut first = None;
    circle::laps_to(&mut map, 60, rectangle(bias), closes, dest, |m, _, closed| {
        if closed && first.is_none() {
            first = Some(m.closure_windings());
        }
    });
    (map, first)
}

#[test]
fn a_first_loop_whose_heading_drifted_past_half_a_turn_is_closed_the_way_the_odometry_turned() {
    // 0.2 rad/s: 4 rad over the first loop (a lap, from second 25 to second 5), more than π. Wrapped, the
    // first closure's heading says 2.3 rad the other way; only the loop's shape (which winding closes it in
    // position) tells them apart
    let bias = 0.2;
    let (map, first) = rectangle_laps(bias, |s| s % 5 == 0, |s| s % 20);
    assert_eq!(first, Some(1), "the first closure is turned");
    let found = map.yaw_rate_bias();
    assert!((found - bias).abs() < 0.1 * bias, "estimated bias {found} rad/s, true {bias}");
    assert_eq!(map.closure_windings(), 1, "the first closure only");
    // 0.1 rad/s drifts 2 rad a lap: the wrapped heading is right and nothing is turned
    let (map, _) = rectangle_laps(0.1, |s| s % 5 == 0, |s| s % 20);
    assert_eq!(map.closure_windings(), 0);
}

#[test]
fn a_closure_to_a_place_0_6_m_off_still_takes_the_turn_the_odometry_made() {
    // the same first loop, but its closure matches the experience of second 2 from second 25 (the place of
    // second 5): 0.6 m off along the same side. The check is about the heading: the loop closes within a
    // quarter of its length only at the winding the odometry turned, so that one is taken; the closure's
    // position error is the robust solve's to weigh
    let (map, first) = rectangle_laps(0.2, |s| s == 25, |_| 2);
    assert_eq!(first, Some(1));
    let found = map.yaw_rate_bias();
    assert!((found - 0.2).abs() < 0.1 * 0.2, "estimated bias {found} rad/s, true 0.2");
}
