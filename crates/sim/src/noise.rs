//! Deterministic hash-based value noise for the procedural textures.
//!
//! Every texture is a pure function of `(seed, coordinates)`, so a world built twice from the same
//! seed is identical and no texture state has to be shared between render threads.

/// A 64-bit mix (SplitMix64 finaliser).
pub(crate) fn mix(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// Uniform value in `[0, 1)` for an integer lattice point.
pub(crate) fn hash2(seed: u64, i: i64, j: i64) -> f32 {
    let h = mix(seed ^ mix((i as u64).wrapping_mul(0x1656_67B1) ^ mix(j as u64)));
    (h >> 40) as f32 / (1u64 << 24) as f32
}

/// Uniform value in `[0, 1)` for one integer.
pub(crate) fn hash1(seed: u64, i: i64) -> f32 {
    hash2(seed, i, 0x5bd1_e995)
}

fn smooth(t: f32) -> f32 {
    t * t * (3.0 - 2.0 * t)
}

/// Smooth value noise in `[0, 1)` at `(x, y)` (lattice spacing 1).
pub(crate) fn value2(seed: u64, x: f32, y: f32) -> f32 {
    let (xf, yf) = (crate::fastmath::floor(x), crate::fastmath::floor(y));
    let (i, j) = (xf as i64, yf as i64);
    let (tx, ty) = (smooth(x - xf), smooth(y - yf));
    let a = hash2(seed, i, j);
    let b = hash2(seed, i + 1, j);
    let c = hash2(seed, i, j + 1);
    let d = hash2(seed, i + 1, j + 1);
    let top = a + (b - a) * tx;
    let bottom = c + (d - c) * tx;
    top + (bottom - top) * ty
}

/// Smooth 1-D value noise in `[0, 1)`.
pub(crate) fn value1(seed: u64, x: f32) -> f32 {
    value2(seed, x, 0.5)
}

/// Fractal (sum of octaves) value noise in `[0, 1)`; `octaves` ≥ 1, each octave doubles the frequency.
pub(crate) fn fbm2(seed: u64, x: f32, y: f32, octaves: u32) -> f32 {
    let (mut sum, mut amp, mut norm, mut f) = (0.0, 1.0, 0.0, 1.0);
    for o in 0..octaves {
        sum += amp * value2(seed.wrapping_add(u64::from(o) * 7919), x * f, y * f);
        norm += amp;
        amp *= 0.5;
        f *= 2.0;
    }
    sum / norm
}

#[cfg(test)]
mod tests {
    use super::*;
    #[test]
    fn noise_is_deterministic_and_bounded() {
        let mut lo = f32::MAX;
        let mut hi = f32::MIN;
        for k in 0..2000 {
            let x = k as f32 * 0.137;
            let v = fbm2(7, x, -x * 0.5, 4);
            assert_eq!(v, fbm2(7, x, -x * 0.5, 4));
            lo = lo.min(v);
            hi = hi.max(v);
        }
        assert!(lo >= 0.0 && hi < 1.0 && hi - lo > 0.3, "{lo} {hi}");
        assert_ne!(value2(1, 0.3, 0.3), value2(2, 0.3, 0.3));
    }
}
