//! Angle helpers. Every angle in cogmap goes through these, so that wrapping is done one way.
//!
//! Names follow OpenRatSLAM's `src/utils/utils.h`: [`wrap_pi`] is `clip_rad_180` (into `(−π, π]`),
//! [`wrap_2pi`] is `clip_rad_360` (into `[0, 2π)`), [`signed_delta`] is `get_signed_delta_rad`.
use std::f64::consts::{PI, TAU};

/// Wraps an angle into `(−π, π]` (OpenRatSLAM `clip_rad_180`).
pub fn wrap_pi(a: f64) -> f64 {
    let mut r = a.rem_euclid(TAU); // [0, 2π)
    if r > PI {
        r -= TAU;
    }
    r
}

/// Wraps an angle into `[0, 2π)` (OpenRatSLAM `clip_rad_360`; the paper's `mod(·, 2π)`).
pub fn wrap_2pi(a: f64) -> f64 {
    let r = a.rem_euclid(TAU);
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
    fn circular_mean_across_the_wrap() {
        let m = weighted_circular_mean([(0.1, 1.0), (TAU - 0.1, 1.0)]).unwrap();
        assert!(m < 1e-12 || (TAU - m) < 1e-12, "{m}");
        let f = fuse(0.0, 3.0, 1.0, 1.0);
        assert!(f > 0.0 && f < 0.5, "{f}");
        assert!(weighted_circular_mean([(0.0, 1.0), (PI, 1.0)]).is_none());
    }
}
