//! `floor` and `round` of `f32` without a libm call, bit-identical to [`f32::floor`] and
//! [`f32::round`] for every input (the default x86-64 target has no SSE4.1 `roundss`, so the std
//! versions are function calls; the renderer makes several per pixel).

/// Below this magnitude an `f32` may have a fraction; at or above it (and for NaN) it is integral.
const FRACTIONAL: f32 = 8_388_608.0; // 2^23

/// Exactly [`f32::floor`]. Branch-free on the fractional range (pixel values are noisy: a
/// branch on the fraction would be mispredicted half of the time).
#[inline]
pub(crate) fn floor(x: f32) -> f32 {
    if x.abs() < FRACTIONAL {
        let i = x as i32;
        let r = i - i32::from(i as f32 > x);
        // A zero result keeps the sign of `x` (floor(-0.0) = -0.0); others have it already.
        (r as f32).copysign(x)
    } else {
        x.floor()
    }
}

/// Exactly [`f32::round`] (half away from zero), branch-free on the fractional range.
#[inline]
pub(crate) fn round(x: f32) -> f32 {
    if x.abs() < FRACTIONAL {
        let i = x as i32;
        // Exact: `x` and its integral part share the exponent range, the difference has ≤ 23 bits.
        let d = x - i as f32;
        let r = i + i32::from(d >= 0.5) - i32::from(d <= -0.5);
        (r as f32).copysign(x)
    } else {
        x.round()
    }
}

/// `v ∈ [0, 1]` to 8 bits: exactly `round(255·v).clamp(0, 255) as u8` (NaN → 0), branch-free so
/// that a loop over a whole image vectorises.
#[inline]
pub(crate) fn unit_to_u8(v: f32) -> u8 {
    // Clamping to [-1, 256] first changes no result; NaN stays NaN, `NaN as i32` is 0 and both
    // comparisons are false, so NaN → 0 as `NaN as u8`.
    let x = (v * 255.0).clamp(-1.0, 256.0);
    let i = x as i32;
    let d = x - i as f32;
    (i + i32::from(d >= 0.5) - i32::from(d <= -0.5)).clamp(0, 255) as u8
}

/// `(floor(x) as isize, x − floor(x))`: the texel index and the weight of the next one, exactly as
/// with [`f32::floor`] (the weight may be `-0.0` where std gives `0.0`; a weight of zero, either
/// sign, leaves the interpolated colour unchanged).
#[inline]
pub(crate) fn floor_frac(x: f32) -> (isize, f32) {
    if x.abs() < FRACTIONAL {
        let i = x as i32;
        let f = i - i32::from(i as f32 > x);
        (f as isize, x - f as f32)
    } else {
        let f = x.floor();
        (f as isize, x - f)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn same(a: f32, b: f32) -> bool {
        a.to_bits() == b.to_bits() || (a.is_nan() && b.is_nan())
    }

    fn check_bits(bits: impl Iterator<Item = u32>) -> usize {
        let mut n = 0;
        for b in bits {
            let x = f32::from_bits(b);
            assert!(same(floor(x), x.floor()), "floor({x:e}) = {} ≠ {}", floor(x), x.floor());
            assert!(same(round(x), x.round()), "round({x:e}) = {} ≠ {}", round(x), x.round());
            assert_eq!(unit_to_u8(x), (x * 255.0).round().clamp(0.0, 255.0) as u8, "{x:e}");
            let (i, t) = floor_frac(x);
            assert!(i == x.floor() as isize && (t == x - x.floor() || x.is_nan() || x.is_infinite()), "{x:e}");
            n += 1;
        }
        n
    }

    #[test]
    fn fast_floor_round_and_to_u8_match_std_on_a_sample_of_all_floats() {
        // Every 251st bit pattern (17 million values of every sign, exponent, NaN and infinity)…
        let n = check_bits((0..=u32::MAX).step_by(251));
        assert!(n > 17_000_000, "{n}");
        // …and every 31st float between -2 and 260, where colours and texel coordinates live.
        let dense = check_bits((0u32..=0x4382_0000).chain(0x8000_0000..=0xC000_0000).step_by(31));
        assert!(dense > 70_000_000, "{dense}");
        for (x, r) in [(0.5, 1.0), (-0.5, -1.0), (2.5, 3.0), (0.499_999_97, 0.0), (-0.0, -0.0)] {
            assert!(same(round(x), r), "{x}");
        }
        assert_eq!([unit_to_u8(f32::NAN), unit_to_u8(-1.0), unit_to_u8(0.5), unit_to_u8(7.0)], [0, 0, 128, 255]);
    }

    /// All 2^32 floats (4–5 minutes in release on a loaded 2-core machine): `cargo test --release -p cogmap-sim -- --ignored exhaustive`.
    #[test]
    #[ignore]
    fn exhaustive_fast_floor_round_and_to_u8_match_std() {
        assert_eq!(check_bits(0..=u32::MAX), 1usize << 32);
    }
}
