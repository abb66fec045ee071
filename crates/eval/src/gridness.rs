//! The gridness score of experimentalists (Sargolini et al. 2006), on firing-rate maps binned on the
//! experience map.
//!
//! 1. [`RateMap::bin`]: a firing-rate map on square bins of the map plane. Each experience is one
//!    visit of its bin with the rate the cell fires at its stored phase; the summed rate and the
//!    occupancy (visits) are each Gaussian-smoothed, then divided (occupancy-normalised), and bins
//!    with (smoothed) occupancy below a floor are unvisited (`NaN`).
//! 2. [`autocorrelogram`]: the spatial autocorrelation `r(τx, τy)`, Pearson's correlation of the map with
//!    itself shifted by `(τx, τy)` bins over the bins both visit (lags with too few such bins are `NaN`).
//! 3. [`gridness`]: the autocorrelogram correlated with itself rotated by 30°, 60°, 90°, 120°, 150°
//!    over an annulus around the central peak (inside: the central peak's radius, where the radial
//!    profile first reaches a minimum; outside: the ring of the six nearest peaks, its radius plus the
//!    central peak's radius; the ring is the profile's first local maximum beyond the central peak). Hexagonal: `min(r60, r120) − max(r30, r90, r150)`; square (the 90°
//!    variant): `r90 − max(r45, r135)`.
use cogmap_attractor::Lattice;
use serde::{Deserialize, Serialize};

/// Binning and smoothing of the firing-rate maps.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RateMapOptions {
    /// Bin size (square bins), metres (default: `0.05`; a tenth of the 0.5 m grid spacing).
    pub bin_m: f64,
    /// Standard deviation of the Gaussian smoothing of rate and occupancy, bins (default: `1.0`).
    pub smooth_bins: f64,
    /// Smallest smoothed occupancy (visits) of a visited bin (default: `0.5`).
    pub min_occupancy: f64,
}

impl Default for RateMapOptions {
    fn default() -> Self {
        RateMapOptions { bin_m: 0.05, smooth_bins: 1.0, min_occupancy: 0.5 }
    }
}

/// A 2-D map of values on square bins, row-major (`v[j·nx + i]` is column `i`, row `j`), `NaN` where
/// undefined.
#[derive(Debug, Clone, PartialEq)]
pub struct RateMap {
    /// Columns.
    pub nx: usize,
    /// Rows.
    pub ny: usize,
    /// Bin size, metres.
    pub bin_m: f64,
    /// Map position of the lower-left corner of bin `(0, 0)`, metres.
    pub origin: [f64; 2],
    /// Values, row-major.
    pub v: Vec<f64>,
}

impl RateMap {
    /// Bins `samples` (map position in metres, rate) into an occupancy-normalised, Gaussian-smoothed
    /// firing-rate map covering the samples (see the module docs). `None` for no finite samples or a
    /// non-positive bin size.
    pub fn bin(samples: &[([f64; 2], f64)], opt: &RateMapOptions) -> Option<RateMap> {
        if !(opt.bin_m > 0.0 && opt.bin_m.is_finite()) {
            return None;
        }
        let ok = |s: &&([f64; 2], f64)| s.0[0].is_finite() && s.0[1].is_finite() && s.1.is_finite();
        let finite: Vec<&([f64; 2], f64)> = samples.iter().filter(ok).collect();
        let lo = [0, 1].map(|k| finite.iter().map(|s| s.0[k]).fold(f64::INFINITY, f64::min));
        let hi = [0, 1].map(|k| finite.iter().map(|s| s.0[k]).fold(f64::NEG_INFINITY, f64::max));
        if finite.is_empty() {
            return None;
        }
        let nx = ((hi[0] - lo[0]) / opt.bin_m).floor() as usize + 1;
        let ny = ((hi[1] - lo[1]) / opt.bin_m).floor() as usize + 1;
        let (mut rate, mut occ) = (vec![0.0; nx * ny], vec![0.0; nx * ny]);
        for (p, r) in finite {
            let i = (((p[0] - lo[0]) / opt.bin_m) as usize).min(nx - 1);
            let j = (((p[1] - lo[1]) / opt.bin_m) as usize).min(ny - 1);
            rate[j * nx + i] += r;
            occ[j * nx + i] += 1.0;
        }
        let rate = smooth(&rate, nx, ny, opt.smooth_bins);
        let occ = smooth(&occ, nx, ny, opt.smooth_bins);
        let v = rate.iter().zip(&occ).map(|(r, o)| if *o >= opt.min_occupancy { r / o } else { f64::NAN }).collect();
        Some(RateMap { nx, ny, bin_m: opt.bin_m, origin: lo, v })
    }

    /// The value at column `i`, row `j`.
    pub fn at(&self, i: usize, j: usize) -> f64 {
        self.v[j * self.nx + i]
    }

    /// The centre of every bin with its value (finite values only), for drawing.
    pub fn points(&self) -> Vec<([f64; 2], f64)> {
        let mut out = Vec::new();
        for j in 0..self.ny {
            for i in 0..self.nx {
                let v = self.at(i, j);
                if v.is_finite() {
                    let x = self.origin[0] + (i as f64 + 0.5) * self.bin_m;
                    let y = self.origin[1] + (j as f64 + 0.5) * self.bin_m;
                    out.push(([x, y], v));
                }
            }
        }
        out
    }
}

/// Separable Gaussian smoothing (σ in bins, kernel ±3σ, zero outside the map); `σ ≤ 0` copies.
fn smooth(v: &[f64], nx: usize, ny: usize, sigma: f64) -> Vec<f64> {
    if sigma.is_nan() || sigma <= 0.0 {
        return v.to_vec();
    }
    let half = (3.0 * sigma).ceil() as isize;
    let k: Vec<f64> = (-half..=half).map(|d| (-(d * d) as f64 / (2.0 * sigma * sigma)).exp()).collect();
    let pass = |src: &[f64], along_x: bool| -> Vec<f64> {
        let mut out = vec![0.0; nx * ny];
        for j in 0..ny as isize {
            for i in 0..nx as isize {
                let mut s = 0.0;
                for (t, w) in k.iter().enumerate() {
                    let d = t as isize - half;
                    let (ii, jj) = if along_x { (i + d, j) } else { (i, j + d) };
                    if ii >= 0 && jj >= 0 && (ii as usize) < nx && (jj as usize) < ny {
                        s += w * src[jj as usize * nx + ii as usize];
                    }
                }
                out[j as usize * nx + i as usize] = s;
            }
        }
        out
    };
    pass(&pass(v, true), false)
}

/// The spatial autocorrelogram of `map` (Sargolini et al. 2006): `(2nx − 1) × (2ny − 1)` values, the
/// centre `(nx − 1, ny − 1)` is lag 0; each is Pearson's correlation over the bins visited both at
/// `x` and `x + τ`, `NaN` where fewer than `min_overlap` such bins.
///
/// Lag `−τ` pairs the same bins as `τ` with the two roles swapped, in the same order, and Pearson's `r`
/// is symmetric in its two variables, so only half the lags are summed and the other half is mirrored
/// (bit for bit the same values).
pub fn autocorrelogram(map: &RateMap, min_overlap: usize) -> RateMap {
    let (nx, ny) = (map.nx as isize, map.ny as isize);
    let (ax, ay) = (2 * map.nx - 1, 2 * map.ny - 1);
    let visited = Visited::new(&map.v);
    let mut v = vec![f64::NAN; ax * ay];
    let at = |tx: isize, ty: isize| ((ty + ny - 1) as usize) * ax + (tx + nx - 1) as usize;
    for ty in 0..ny {
        let first_tx = if ty == 0 { 0 } else { -(nx - 1) };
        for tx in first_tx..nx {
            let mut p = Pearson::default();
            let (i0, i1) = (0.max(-tx), nx.min(nx - tx));
            for j in 0..ny - ty {
                let a = (j * nx + i0) as usize..(j * nx + i1) as usize;
                let b = ((j + ty) * nx + i0 + tx) as usize..((j + ty) * nx + i1 + tx) as usize;
                visited.add_pairs(&mut p, a, b);
            }
            if p.n < min_overlap.max(2) {
                continue;
            }
            if let Some(r) = p.r() {
                v[at(tx, ty)] = r;
                v[at(-tx, -ty)] = r;
            }
        }
    }
    RateMap {
        nx: ax,
        ny: ay,
        bin_m: map.bin_m,
        origin: [-(nx as f64 - 0.5) * map.bin_m, -(ny as f64 - 0.5) * map.bin_m],
        v,
    }
}

/// A rate map's values laid out for branch-free pair sums: the value (0 where unvisited), its square
/// and a 0/1 mask. Adding the zeros of unvisited bins leaves every sum exactly as skipping them would.
struct Visited {
    value: Vec<f64>,
    square: Vec<f64>,
    mask: Vec<f64>,
}

impl Visited {
    fn new(v: &[f64]) -> Self {
        let value: Vec<f64> = v.iter().map(|&x| if x.is_finite() { x } else { 0.0 }).collect();
        let square = value.iter().map(|x| x * x).collect();
        let mask = v.iter().map(|x| if x.is_finite() { 1.0 } else { 0.0 }).collect();
        Visited { value, square, mask }
    }

    /// [`Pearson::add`] of the pairs `(v[a_k], v[b_k])` where both are visited.
    fn add_pairs(&self, p: &mut Pearson, a: std::ops::Range<usize>, b: std::ops::Range<usize>) {
        let (va, vb) = (&self.value[a.clone()], &self.value[b.clone()]);
        let (qa, qb) = (&self.square[a.clone()], &self.square[b.clone()]);
        let (ma, mb) = (&self.mask[a], &self.mask[b]);
        let mut n = 0.0;
        for k in 0..va.len() {
            let both = ma[k] * mb[k];
            n += both;
            p.sa += va[k] * mb[k];
            p.sb += vb[k] * ma[k];
            p.saa += qa[k] * mb[k];
            p.sbb += qb[k] * ma[k];
            p.sab += va[k] * vb[k];
        }
        p.n += n as usize;
    }
}

/// A gridness score and the annulus it was computed over.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Gridness {
    /// The score: `min(r60, r120) − max(r30, r90, r150)` (hexagonal) or `r90 − max(r45, r135)`
    /// (square).
    pub score: f64,
    /// Which rotations scored it.
    pub lattice: Lattice,
    /// Inner radius of the annulus (the central peak), metres.
    pub inner_m: f64,
    /// Outer radius of the annulus, metres.
    pub outer_m: f64,
    /// Radius of the ring of nearest peaks (≈ the grid spacing), metres.
    pub spacing_m: f64,
}

/// Pearson's correlation of `ac` with `ac` rotated by `deg` about its centre (nearest-bin lookup) over
/// the bins with `inner ≤ r ≤ outer` (bins).
fn rotated_correlation(ac: &RateMap, deg: f64, inner: f64, outer: f64) -> f64 {
    let (cx, cy) = ((ac.nx / 2) as f64, (ac.ny / 2) as f64);
    let (s, c) = deg.to_radians().sin_cos();
    let mut p = Pearson::default();
    for j in 0..ac.ny {
        for i in 0..ac.nx {
            let (x, y) = (i as f64 - cx, j as f64 - cy);
            let r = x.hypot(y);
            if r < inner || r > outer {
                continue;
            }
            let (xr, yr) = (c * x - s * y + cx, s * x + c * y + cy);
            let (ir, jr) = (xr.round(), yr.round());
            if ir < 0.0 || jr < 0.0 || ir >= ac.nx as f64 || jr >= ac.ny as f64 {
                continue;
            }
            p.add(ac.at(i, j), ac.at(ir as usize, jr as usize));
        }
    }
    if p.n < 3 {
        return f64::NAN;
    }
    p.r().unwrap_or(f64::NAN)
}

/// Pearson's correlation accumulated over the pairs where both values are finite.
#[derive(Debug, Default)]
struct Pearson {
    n: usize,
    sa: f64,
    sb: f64,
    saa: f64,
    sbb: f64,
    sab: f64,
}

impl Pearson {
    fn add(&mut self, a: f64, b: f64) {
        if a.is_finite() && b.is_finite() {
            self.n += 1;
            self.sa += a;
            self.sb += b;
            self.saa += a * a;
            self.sbb += b * b;
            self.sab += a * b;
        }
    }

    /// `(n·Σab − Σa·Σb) / √((n·Σa² − (Σa)²)(n·Σb² − (Σb)²))`; `None` when either variance is 0 (or the
    /// sums are not finite).
    fn r(&self) -> Option<f64> {
        let n = self.n as f64;
        let var = (n * self.saa - self.sa * self.sa) * (n * self.sbb - self.sb * self.sb);
        (var > 0.0).then(|| (n * self.sab - self.sa * self.sb) / var.sqrt())
    }
}

/// The gridness of an autocorrelogram ([`autocorrelogram`]) for `lattice`'s symmetry (see the module
/// docs). `None` when the annulus cannot be found or the correlations are undefined.
pub fn gridness(ac: &RateMap, lattice: Lattice) -> Option<Gridness> {
    let (cx, cy) = ((ac.nx / 2) as f64, (ac.ny / 2) as f64);
    let max_r = cx.min(cy).floor() as usize;
    // radial profile: mean autocorrelation per integer radius
    let mut sum = vec![0.0; max_r + 1];
    let mut cnt = vec![0.0; max_r + 1];
    for j in 0..ac.ny {
        for i in 0..ac.nx {
            let r = (i as f64 - cx).hypot(j as f64 - cy).round() as usize;
            let v = ac.at(i, j);
            if r <= max_r && v.is_finite() {
                sum[r] += v;
                cnt[r] += 1.0;
            }
        }
    }
    let prof: Vec<f64> = sum.iter().zip(&cnt).map(|(s, c)| if *c > 0.0 { s / c } else { f64::NAN }).collect();
    // the central peak ends at the profile's first local minimum (or where it first drops below 0)
    let inner = (1..max_r).find(|&r| prof[r] < 0.0 || (prof[r] <= prof[r - 1] && prof[r] <= prof[r + 1]))?;
    // the ring of the six nearest peaks: the profile's first local maximum beyond the central peak
    let first_max =
        (inner + 1..max_r).find(|&r| prof[r] >= prof[r - 1] && prof[r] >= prof[r + 1] && prof[r].is_finite());
    let peak = match first_max {
        Some(r) => r,
        None => (inner + 1..=max_r).filter(|&r| prof[r].is_finite()).max_by(|&a, &b| prof[a].total_cmp(&prof[b]))?,
    };
    let outer = (peak + inner).min(max_r);
    let (inner_f, outer_f) = (inner as f64, outer as f64);
    let r = |deg: f64| rotated_correlation(ac, deg, inner_f, outer_f);
    let score = match lattice {
        Lattice::Hexagonal => r(60.0).min(r(120.0)) - r(30.0).max(r(90.0)).max(r(150.0)),
        Lattice::Square => r(90.0) - r(45.0).max(r(135.0)),
    };
    score.is_finite().then_some(Gridness {
        score,
        lattice,
        inner_m: inner_f * ac.bin_m,
        outer_m: outer_f * ac.bin_m,
        spacing_m: peak as f64 * ac.bin_m,
    })
}

/// The median of the finite values, `None` for none.
pub fn median(v: &[f64]) -> Option<f64> {
    let mut v: Vec<f64> = v.iter().copied().filter(|x| x.is_finite()).collect();
    if v.is_empty() {
        return None;
    }
    v.sort_by(f64::total_cmp);
    let m = v.len() / 2;
    Some(if v.len() % 2 == 1 { v[m] } else { 0.5 * (v[m - 1] + v[m]) })
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;
    use std::f64::consts::{PI, TAU};

    /// Samples on a 3 × 2.4 m area every 2 cm, rate `f(x, y)`.
    fn sampled(f: impl Fn(f64, f64) -> f64) -> Vec<([f64; 2], f64)> {
        let mut s = Vec::new();
        for j in 0..120 {
            for i in 0..150 {
                let (x, y) = (i as f64 * 0.02, j as f64 * 0.02);
                s.push(([x, y], f(x, y)));
            }
        }
        s
    }

    /// A hexagonal (or square) grid cell of spacing 0.5 m: Gaussian fields at the lattice points.
    fn lattice_rate(lattice: Lattice, x: f64, y: f64) -> f64 {
        let k = TAU / 0.5;
        let phi = lattice.wrap(lattice.to_phase([k * x, k * y]));
        let d = lattice.distance([0.0, 0.0], phi);
        (-d * d / (2.0 * 0.8 * 0.8)).exp()
    }

    fn score(samples: &[([f64; 2], f64)], lattice: Lattice) -> f64 {
        let map = RateMap::bin(samples, &RateMapOptions::default()).unwrap();
        let ac = autocorrelogram(&map, 20);
        gridness(&ac, lattice).map_or(f64::NAN, |g| g.score)
    }

    /// The autocorrelogram's definition, lag by lag, skipping unvisited bins.
    fn autocorrelogram_by_definition(map: &RateMap, min_overlap: usize) -> Vec<f64> {
        let (nx, ny) = (map.nx as isize, map.ny as isize);
        let mut v = Vec::new();
        for ty in -(ny - 1)..ny {
            for tx in -(nx - 1)..nx {
                let mut p = Pearson::default();
                for j in 0.max(-ty)..ny.min(ny - ty) {
                    for i in 0.max(-tx)..nx.min(nx - tx) {
                        p.add(map.v[(j * nx + i) as usize], map.v[((j + ty) * nx + i + tx) as usize]);
                    }
                }
                v.push(if p.n < min_overlap.max(2) { f64::NAN } else { p.r().unwrap_or(f64::NAN) });
            }
        }
        v
    }

    #[test]
    fn the_autocorrelogram_equals_its_definition_bit_for_bit() {
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let (nx, ny) = (23, 17);
        // a third of the bins unvisited
        let v = (0..nx * ny).map(|_| if rng.gen::<f64>() < 0.33 { f64::NAN } else { rng.gen::<f64>() * 5.0 });
        let map = RateMap { nx, ny, bin_m: 0.05, origin: [0.0, 0.0], v: v.collect() };
        let fast = autocorrelogram(&map, 20);
        let slow = autocorrelogram_by_definition(&map, 20);
        assert_eq!(fast.v.len(), slow.len());
        let defined = slow.iter().filter(|r| r.is_finite()).count();
        assert!(defined > slow.len() / 2, "{defined} of {} lags defined", slow.len());
        for (k, (a, b)) in fast.v.iter().zip(&slow).enumerate() {
            assert!(a.to_bits() == b.to_bits() || (a.is_nan() && b.is_nan()), "lag {k}: {a} vs {b}");
        }
    }

    #[test]
    fn a_hexagonal_map_scores_above_one_and_a_random_one_near_zero() {
        let hex = sampled(|x, y| lattice_rate(Lattice::Hexagonal, x, y));
        let g = score(&hex, Lattice::Hexagonal);
        assert!(g > 1.0, "hexagonal gridness {g}");
        let map = RateMap::bin(&hex, &RateMapOptions::default()).unwrap();
        let found = gridness(&autocorrelogram(&map, 20), Lattice::Hexagonal).unwrap();
        assert!((found.spacing_m - 0.5).abs() <= 0.05, "{found:?}");
        // the square variant scores the hexagonal map low, and a square map high
        assert!(score(&hex, Lattice::Square) < 0.3);
        let square = sampled(|x, y| lattice_rate(Lattice::Square, x, y));
        assert!(score(&square, Lattice::Square) > 1.0);
        assert!(score(&square, Lattice::Hexagonal) < 0.3);
        // random rates (smoothed white noise): ≈ 0
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        let mut scores = Vec::new();
        for _ in 0..10 {
            let noise = sampled(|_, _| 0.0).into_iter().map(|(p, _)| (p, rng.gen_range(0.0..1.0))).collect::<Vec<_>>();
            scores.push(score(&noise, Lattice::Hexagonal));
        }
        let m = median(&scores).unwrap();
        assert!(m.abs() < 0.25, "random gridness {scores:?}");
    }

    #[test]
    fn binning_normalises_by_occupancy() {
        // bin (0, 0) visited 3× at rate 1, bin (1, 0) once at rate 0.2: no smoothing ⇒ 1 and 0.2
        let s = [([0.01, 0.01], 1.0), ([0.02, 0.02], 1.0), ([0.03, 0.01], 1.0), ([0.07, 0.01], 0.2)];
        let opt = RateMapOptions { bin_m: 0.05, smooth_bins: 0.0, min_occupancy: 0.5 };
        let m = RateMap::bin(&s, &opt).unwrap();
        assert_eq!((m.nx, m.ny), (2, 1));
        assert!((m.at(0, 0) - 1.0).abs() < 1e-12 && (m.at(1, 0) - 0.2).abs() < 1e-12);
        // smoothed: a constant rate stays constant wherever visited
        let flat = sampled(|_, _| 0.7);
        let m = RateMap::bin(&flat, &RateMapOptions::default()).unwrap();
        assert!(m.v.iter().all(|v| (v - 0.7).abs() < 1e-9));
        // unvisited bins are NaN
        let s = [([0.0, 0.0], 1.0), ([1.0, 0.0], 1.0)];
        let m = RateMap::bin(&s, &RateMapOptions::default()).unwrap();
        assert!(m.at(10, 0).is_nan() && m.at(0, 0).is_finite());
        assert!(RateMap::bin(&[], &RateMapOptions::default()).is_none());
        // the autocorrelogram is 1 at lag 0 and symmetric
        let hex = sampled(|x, y| lattice_rate(Lattice::Hexagonal, x, y));
        let map = RateMap::bin(&hex, &RateMapOptions::default()).unwrap();
        let ac = autocorrelogram(&map, 20);
        assert!((ac.at(map.nx - 1, map.ny - 1) - 1.0).abs() < 1e-9);
        assert!((ac.at(map.nx + 4, map.ny + 2) - ac.at(map.nx - 6, map.ny - 4)).abs() < 1e-9);
        let _ = PI;
    }
}
