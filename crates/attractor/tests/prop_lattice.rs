//! Property tests of the grid modules' lattices (`cogmap_attractor::Lattice`): the minimum-image
//! distance is a distance on the torus (symmetric, zero on the diagonal, invariant under lattice
//! vectors and translations, never longer than the plain per-axis wrap), and phase and neural-frame
//! position convert into each other without loss.
use cogmap_attractor::Lattice;
use cogmap_core::angle::signed_delta;
use proptest::prelude::*;
use std::f64::consts::{PI, TAU};

fn lattice() -> impl Strategy<Value = Lattice> {
    prop_oneof![Just(Lattice::Square), Just(Lattice::Hexagonal)]
}

/// A phase pair anywhere (not wrapped: a few turns either way).
fn phase() -> impl Strategy<Value = [f64; 2]> {
    [-20.0..20.0f64, -20.0..20.0f64]
}

/// The metric length of the plain per-axis wrap (no other image tried).
fn plain(l: Lattice, from: [f64; 2], to: [f64; 2]) -> f64 {
    let m = l.to_metric([signed_delta(from[0], to[0]), signed_delta(from[1], to[1])]);
    m[0].hypot(m[1])
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(2048))]

    #[test]
    fn the_distance_is_symmetric_and_zero_on_the_diagonal(l in lattice(), p in phase(), q in phase()) {
        let (pq, qp) = (l.distance(p, q), l.distance(q, p));
        prop_assert!((pq - qp).abs() <= 1e-9, "{l:?}: d(p, q) = {pq}, d(q, p) = {qp}");
        prop_assert!(pq >= 0.0);
        prop_assert!(l.distance(p, p) <= 1e-12);
    }

    #[test]
    fn the_minimum_image_is_never_longer_than_the_plain_wrap(l in lattice(), p in phase(), q in phase()) {
        let (d, w) = (l.distance(p, q), plain(l, p, q));
        prop_assert!(d <= w + 1e-12, "{l:?}: minimum image {d} > plain wrap {w}");
        // And no point is farther from another than the lattice's covering radius:
        // half the square's diagonal, or the hexagon's circumradius 2π/√3.
        let radius = match l {
            Lattice::Square => PI * 2f64.sqrt(),
            Lattice::Hexagonal => TAU / 3f64.sqrt(),
        };
        prop_assert!(d <= radius + 1e-9, "{l:?}: {d} > {radius}");
    }

    #[test]
    fn the_distance_ignores_lattice_vectors(
        l in lattice(), p in phase(), q in phase(), i in -3i32..=3, j in -3i32..=3,
    ) {
        // A lattice vector: a whole turn of each phase axis (the step λ·B·(i, j) in the neural frame).
        let k = [TAU * f64::from(i), TAU * f64::from(j)];
        let moved = [q[0] + k[0], q[1] + k[1]];
        let (a, b) = (l.distance(p, q), l.distance(p, moved));
        prop_assert!((a - b).abs() <= 1e-9, "{l:?}: {a} vs {b} after adding {k:?}");
        // The same vector written as a neural-frame displacement maps onto whole turns.
        let step = l.to_phase(l.to_metric(k));
        prop_assert!(l.distance([0.0, 0.0], l.wrap(step)) <= 1e-9);
    }

    #[test]
    fn the_distance_ignores_a_common_translation(l in lattice(), p in phase(), q in phase(), s in phase()) {
        let (a, b) = (l.distance(p, q), l.distance([p[0] + s[0], p[1] + s[1]], [q[0] + s[0], q[1] + s[1]]));
        prop_assert!((a - b).abs() <= 1e-9, "{l:?}: {a} vs {b}");
    }

    #[test]
    fn the_delta_leads_from_one_phase_to_the_other(l in lattice(), p in phase(), q in phase()) {
        let d = l.delta(p, q);
        let reached = l.wrap([p[0] + d[0], p[1] + d[1]]);
        prop_assert!(l.distance(reached, l.wrap(q)) <= 1e-9, "{l:?}: {p:?} + {d:?} = {reached:?}, not {q:?}");
        let m = l.metric_delta(p, q);
        prop_assert!((m[0].hypot(m[1]) - l.distance(p, q)).abs() <= 1e-12);
    }

    #[test]
    fn phase_and_position_round_trip(l in lattice(), d in phase()) {
        let back = l.to_metric(l.to_phase(d));
        prop_assert!((back[0] - d[0]).abs() <= 1e-12 && (back[1] - d[1]).abs() <= 1e-12, "{l:?}: {d:?} -> {back:?}");
        let again = l.to_phase(l.to_metric(d));
        prop_assert!((again[0] - d[0]).abs() <= 1e-12 && (again[1] - d[1]).abs() <= 1e-12, "{l:?}: {d:?} -> {again:?}");
        // Phase is linear in the displacement: twice the way is twice the phase.
        let (one, two) = (l.to_phase(d), l.to_phase([2.0 * d[0], 2.0 * d[1]]));
        prop_assert!((two[0] - 2.0 * one[0]).abs() <= 1e-12 && (two[1] - 2.0 * one[1]).abs() <= 1e-12);
    }

    #[test]
    fn fusion_lands_on_the_way_between(l in lattice(), a in phase(), b in phase(), wa in 0.01..10.0f64, wb in 0.01..10.0f64) {
        let m = l.fuse(a, wa, b, wb);
        prop_assert!((0.0..TAU).contains(&m[0]) && (0.0..TAU).contains(&m[1]), "{m:?} not wrapped");
        if l == Lattice::Hexagonal {
            // On the minimum-image geodesic, wb/(wa + wb) of the way from a.
            let full = l.distance(a, b);
            let f = wb / (wa + wb);
            prop_assert!((l.distance(a, m) - f * full).abs() <= 1e-9, "{} vs {}", l.distance(a, m), f * full);
            prop_assert!((l.distance(m, b) - (1.0 - f) * full).abs() <= 1e-9);
        }
    }
}
