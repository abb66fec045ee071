//! Property tests of the angle helpers every wrap in cogmap goes through: ranges, congruence
//! modulo 2π, and the shortest signed difference.
use cogmap_core::angle::{signed_delta, wrap_2pi, wrap_pi};
use proptest::prelude::*;
use std::f64::consts::{PI, TAU};

/// Angles as they occur (several turns either way, plus the boundaries exactly).
fn angle() -> impl Strategy<Value = f64> {
    prop_oneof![
        8 => -50.0..50.0f64,
        1 => prop::sample::select(vec![0.0, PI, -PI, TAU, -TAU, 3.0 * PI, -3.0 * PI, 1e-300, -1e-300]),
    ]
}

/// `a − b` is a whole number of turns, to rounding of the larger magnitude.
fn congruent(a: f64, b: f64) -> bool {
    let turns = (a - b) / TAU;
    (turns - turns.round()).abs() <= 1e-12 * (1.0 + a.abs().max(b.abs()))
}

/// The two angles are the same point of the circle.
fn same_on_circle(a: f64, b: f64) -> bool {
    let d = (a - b).rem_euclid(TAU);
    d.min(TAU - d) <= 1e-9
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(2048))]

    #[test]
    fn wrap_pi_lands_in_the_half_open_range_and_keeps_the_angle(a in angle()) {
        let w = wrap_pi(a);
        prop_assert!(w > -PI && w <= PI, "wrap_pi({a}) = {w}");
        prop_assert!(congruent(a, w), "wrap_pi({a}) = {w} is not a whole number of turns away");
    }

    #[test]
    fn wrap_2pi_lands_in_the_half_open_range_and_keeps_the_angle(a in angle()) {
        let w = wrap_2pi(a);
        prop_assert!((0.0..TAU).contains(&w), "wrap_2pi({a}) = {w}");
        prop_assert!(congruent(a, w), "wrap_2pi({a}) = {w}");
    }

    #[test]
    fn wrapping_ignores_whole_turns_and_is_idempotent(a in -20.0..20.0f64, k in -5i32..=5) {
        let shifted = a + f64::from(k) * TAU;
        prop_assert!(same_on_circle(wrap_pi(a), wrap_pi(shifted)));
        prop_assert!(same_on_circle(wrap_2pi(a), wrap_2pi(shifted)));
        prop_assert!(same_on_circle(wrap_pi(wrap_pi(a)), wrap_pi(a)));
        prop_assert!((wrap_2pi(wrap_2pi(a)) - wrap_2pi(a)).abs() <= 1e-12);
        // The two wraps name the same point.
        prop_assert!(same_on_circle(wrap_pi(a), wrap_2pi(a)));
    }

    #[test]
    fn signed_delta_goes_from_one_angle_to_the_other(from in angle(), to in angle()) {
        let d = signed_delta(from, to);
        prop_assert!(d > -PI && d <= PI, "signed_delta({from}, {to}) = {d}");
        prop_assert!(same_on_circle(from + d, to), "{from} + {d} is not {to}");
    }

    #[test]
    fn signed_delta_is_the_shortest_way(from in angle(), to in angle(), k in -3i32..=3) {
        let d = signed_delta(from, to);
        // Any other way round, `to − from + 2πk`, is at least as long.
        let other = to - from + f64::from(k) * TAU;
        let tol = 1e-12 * (1.0 + from.abs() + to.abs());
        prop_assert!(d.abs() <= other.abs() + tol, "|{d}| > |{other}|");
    }

    #[test]
    fn signed_delta_is_antisymmetric_except_half_a_turn(from in angle(), to in angle()) {
        let (ab, ba) = (signed_delta(from, to), signed_delta(to, from));
        let tol = 1e-12 * (1.0 + from.abs() + to.abs());
        if ab.abs() < PI - 1e-9 {
            prop_assert!((ab + ba).abs() <= tol, "{ab} and {ba}");
        } else {
            // Half a turn both ways: each is +π (the range is (−π, π]).
            prop_assert!(ab.abs() > PI - 1e-9 && ba.abs() > PI - 1e-9, "{ab} and {ba}");
        }
    }

    #[test]
    fn signed_delta_depends_only_on_the_difference(from in -20.0..20.0f64, to in -20.0..20.0f64, s in -20.0..20.0f64) {
        prop_assert!(same_on_circle(signed_delta(from + s, to + s), signed_delta(from, to)));
    }
}
