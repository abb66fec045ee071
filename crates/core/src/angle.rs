//! Angle helpers. Every angle in cogmap goes through these, so that wrapping is done one way.
//!
//! Names follow OpenRatSLAM's `src/utils/utils.h`: [`wrap_pi`] is `clip_rad_180` (into `(−π, π]`),
//! [`wrap_2pi`] is `clip_rad_360` (into `[0, 2π)`), [`signed_delta`] is `get_signed_delta_rad`.
use std::f64::consts::{PI, TAU};

/// `a.rem_euclid(2π)`, bit for bit, without the division of `fmod` for the angles met in practice:
/// within one turn below or above `[0, 2π)` the remainder is `a`, `a + 2π` or `a − 2π` (exact for
/// `a ∈ [2π, 4π)` by Sterbenz' lemma, and what `rem_euclid` computes below zero).
#[inline]
fn rem_tau(a: f64) -> f64 {
    if (0.0..TAU).contains(&a) {
        a
    } else if a > -TAU && a < 0.0 {
        a + TAU
    } else if (TAU..2.0 * TAU).contains(&a) {
        a - TAU
    } else {
        a.rem_euclid(TAU)
    }
}

/// Wraps an angle into `(−π, π]` (OpenRatSLAM `clip_rad_180`).
pub fn wrap_pi(a: f64) -> f64 {
    let mut r = rem_tau(a); // [0, 2π)
    if r > PI {
        r -= TAU;
    }
    r
}

/// Wraps an angle into `[0, 2π)` (OpenRatSLAM `clip_rad_360`; the paper's `mod(·, 2π)`).
pub fn wrap_2pi(a: f64) -> f64 {
    let r = rem_tau(a);
    // rem_euclid can return exactly TAU for tiny negative inputs
    if r >= TAU {
        0.0
    } else {
        r
    }
}

/// The shortest signed angle from `from` to `to`, in `(−π, π]` (OpenRatSLAM `get_signed_delta_rad`).
pub fn signed_delta(from: f64, to: f64) -> f64 {
    wrap_pi(to - from)
}

/// Weighted circular mean of angles: `atan2(Σ wᵢ sin aᵢ, Σ wᵢ cos aᵢ)` wrapped into `[0, 2π)`.
///
/// This is the circle's version of the paper's weighted mean `(μ₁/σ₁² + μ₂/σ₂²)·σ²`, which on the
/// real line would average 0.1 and 6.2 rad to 3.15 instead of ≈ 0. Returns `None` when the resultant
/// vanishes (below 1e-12 of the total weight: no defined mean).
pub fn weighted_circular_mean(samples: impl IntoIterator<Item = (f64, f64)>) -> Option<f64> {
    let (mut s, mut c, mut total) = (0.0, 0.0, 0.0);
    for (a, w) in samples {
        s += w * a.sin();
        c += w * a.cos();
        total += w.abs();
    }
    if s.hypot(c) <= 1e-12 * total || total == 0.0 {
        None
    } else {
        Some(wrap_2pi(s.atan2(c)))
    }
}

/// Weighted circular mean of two angles, the form every Gaussian fusion step in the attractor uses.
///
/// Equal to `a` when `wb = 0` and to `b` when `wa = 0`; falls back to `a` if the two cancel exactly.
pub fn fuse(a: f64, wa: f64, b: f64, wb: f64) -> f64 {
    // a + wb/(wa+wb)·δ would be the small-angle form; the circular mean is exact on the circle.
    weighted_circular_mean([(a, wa), (b, wb)]).unwrap_or_else(|| wrap_2pi(a))
}

#[cfg(test)]
mod tests {
    use super::*;
    #[test]
    fn wraps() {
        assert!((wrap_pi(PI) - PI).abs() < 1e-12);
        assert!((wrap_pi(-PI) - PI).abs() < 1e-12);
        assert!((wrap_pi(1.5 * PI) + 0.5 * PI).abs() < 1e-12);
        assert!((wrap_2pi(-0.5) - (TAU - 0.5)).abs() < 1e-12);
        assert_eq!(wrap_2pi(-1e-18), 0.0);
        assert!(wrap_2pi(-1e-18) < TAU);
        assert!((signed_delta(0.1, TAU - 0.1) + 0.2).abs() < 1e-12);
    }
    #[test]
    fn the_fast_remainder_is_rem_euclid_bit_for_bit() {
        // edges of every range, tiny and huge values, signed zeros, and a dense sweep over ±3 turns
        let mut cases = vec![0.0, -0.0, TAU, -TAU, 2.0 * TAU, -2.0 * TAU, 1e-300, -1e-300, 1e300, -1e300];
        for x in [TAU, 2.0 * TAU, PI] {
            cases.extend([x.next_up(), x.next_down(), -x.next_up(), -x.next_down()]);
        }
        cases.extend((-60_000..60_000).map(|k| f64::from(k) * 3.0e-4 * PI + 1e-9 * f64::from(k % 7)));
        for a in cases {
            assert_eq!(rem_tau(a).to_bits(), a.rem_euclid(TAU).to_bits(), "{a:e}");
        }
        assert!(rem_tau(f64::NAN).is_nan() && rem_tau(f64::INFINITY).is_nan());
    }
    #[test]
    fn circular_mean_across_the_wrap() {
        let m = weighted_circular_mean([(0.1, 1.0), (TAU - 0.1, 1.0)]).unwrap();
        assert!(m < 1e-12 || (TAU - m) < 1e-12, "{m}");
        let f = fuse(0.0, 3.0, 1.0, 1.0);
        assert!(f > 0.0 && f < 0.5, "{f}");
        assert!(weighted_circular_mean([(0.0, 1.0), (PI, 1.0)]).is_none());
    }
}
