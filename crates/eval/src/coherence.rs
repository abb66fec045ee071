//! Phase coherence: how well the stored phases follow one affine map from position.
//!
//! A globally coherent grid code is `φ_n ≡ v_scale·R(θ_rot)·p_n + c (mod 2π)` for one offset `c`; a
//! coherent HD code is `θ_n ≡ heading_n + c`. The residual of each experience is
//! `r_n = wrap(φ_n − v_scale·R(θ_rot)·p_n − c)` with `c` the circular mean of `φ_n − v_scale·R(θ_rot)·p_n`,
//! per axis; the coherence is the root mean square of `r_n`. 0 is perfectly coherent; phases that do
//! not depend on position (uniform on the circle) give `π/√3 ≈ 1.81` rad.
//!
//! On the hexagonal lattice `v_scale·R(θ_rot)·p_n` is taken in the lattice's phase coordinates
//! ([`NeuralFrame::phase_of`]) and `r_n` is the minimum-image metric residual
//! ([`cogmap_attractor::Lattice::metric_delta`], rad along the neural frame's axes, a spacing is `2π`),
//! with `c` refined on the lattice; scrambled phases then give `π·√(5/18) ≈ 1.66` rad per axis (a
//! uniform point in the hexagon around the nearest lattice point).
//!
//! The two lattices' residuals are one quantity: on the square lattice the per-axis wrap *is* the
//! minimum image, so both are the metric distance from the phase to the nearest image of the code's
//! prediction, along the neural frame's axes, a spacing being `2π`. They differ only for phases near
//! the edge of the lattice's cell (a square or a hexagon), which is why scrambled phases give 1.81
//! and 1.66 rad; for a coherent code (residuals well below a spacing) the same position error gives
//! the same residual on both. [`Coherence::grid_residual_m`] states it in metres, comparable across
//! lattices and spacings.
use cogmap_attractor::Lattice;
use cogmap_core::{angle, Pose2};
use cogmap_pipeline::NeuralFrame;
use serde::{Deserialize, Serialize};

/// Circular RMS residuals of one phase set against one set of positions, radians.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Coherence {
    /// HD phase against heading.
    pub hd_rad: f64,
    /// Grid phase x against `(v_scale·R(θ_rot)·p)_x`.
    pub grid_x_rad: f64,
    /// Grid phase y against `(v_scale·R(θ_rot)·p)_y`.
    pub grid_y_rad: f64,
    /// Both grid axes together: `√((rms_x² + rms_y²)/2)`.
    pub grid_rad: f64,
    /// Experiences measured.
    pub n: usize,
}

impl Coherence {
    /// The grid residual in metres, `grid_rad·λ/2π` for spacing `λ` (`spacing_m`): the RMS position
    /// error per axis the phases imply, the same quantity for both lattices (see the module docs).
    pub fn grid_residual_m(&self, spacing_m: f64) -> f64 {
        self.grid_rad * spacing_m / std::f64::consts::TAU
    }
}

/// The circular RMS of `wrap(uᵢ − c)` with `c` the circular mean of `uᵢ`; `None` for no samples.
pub fn circular_rms_about_mean(u: &[f64]) -> Option<f64> {
    if u.is_empty() {
        return None;
    }
    let c = angle::weighted_circular_mean(u.iter().map(|&a| (a, 1.0))).unwrap_or(0.0);
    let ss: f64 = u.iter().map(|&a| angle::signed_delta(c, a).powi(2)).sum();
    Some((ss / u.len() as f64).sqrt())
}

/// The mean phase of the points `(u_x[i], u_y[i])` on the torus: per-axis circular means, refined on
/// the hexagonal lattice by the mean minimum-image difference (three steps). `[0, 0]` for none.
fn lattice_mean(u_x: &[f64], u_y: &[f64], lattice: Lattice) -> [f64; 2] {
    let n = u_x.len().min(u_y.len());
    let mean = |u: &[f64]| angle::weighted_circular_mean(u.iter().map(|&a| (a, 1.0))).unwrap_or(0.0);
    let mut c = [mean(u_x), mean(u_y)];
    if lattice == Lattice::Hexagonal && n > 0 {
        for _ in 0..3 {
            let (mut sx, mut sy) = (0.0, 0.0);
            for i in 0..n {
                let d = lattice.delta(c, [u_x[i], u_y[i]]);
                sx += d[0];
                sy += d[1];
            }
            c = lattice.wrap([c[0] + sx / n as f64, c[1] + sy / n as f64]);
        }
    }
    c
}

/// The offset `c` of grid phases `grid[n]` against positions `at[n]`: the lattice mean of
/// `φ_n − v_scale·R(θ_rot)·p_n` (the phase the code gives the map origin). `None` for no samples.
pub fn grid_offset(grid: &[[f64; 2]], at: &[[f64; 2]], frame: &NeuralFrame) -> Option<[f64; 2]> {
    let n = grid.len().min(at.len());
    if n == 0 {
        return None;
    }
    let (mut u_x, mut u_y) = (Vec::with_capacity(n), Vec::with_capacity(n));
    for i in 0..n {
        let [px, py] = frame.phase_of(at[i][0], at[i][1]);
        u_x.push(grid[i][0] - px);
        u_y.push(grid[i][1] - py);
    }
    Some(lattice_mean(&u_x, &u_y, frame.lattice))
}

/// Coherence of HD phases `hd[n]` and grid phases `grid[n]` against poses `at[n]` (the same length;
/// extra entries are ignored). `None` for no experiences.
pub fn coherence(hd: &[f64], grid: &[[f64; 2]], at: &[Pose2], frame: &NeuralFrame) -> Option<Coherence> {
    let n = hd.len().min(grid.len()).min(at.len());
    if n == 0 {
        return None;
    }
    let mut u_hd = Vec::with_capacity(n);
    let (mut u_x, mut u_y) = (Vec::with_capacity(n), Vec::with_capacity(n));
    for i in 0..n {
        u_hd.push(hd[i] - at[i].theta);
        let [px, py] = frame.phase_of(at[i].x, at[i].y);
        u_x.push(grid[i][0] - px);
        u_y.push(grid[i][1] - py);
    }
    let hd_rad = circular_rms_about_mean(&u_hd)?;
    let lattice = frame.lattice;
    let c = lattice_mean(&u_x, &u_y, lattice);
    let (mut ss_x, mut ss_y) = (0.0, 0.0);
    for i in 0..n {
        let r = lattice.metric_delta(c, [u_x[i], u_y[i]]);
        ss_x += r[0].powi(2);
        ss_y += r[1].powi(2);
    }
    let grid_x_rad = (ss_x / n as f64).sqrt();
    let grid_y_rad = (ss_y / n as f64).sqrt();
    Some(Coherence {
        hd_rad,
        grid_x_rad,
        grid_y_rad,
        grid_rad: ((grid_x_rad.powi(2) + grid_y_rad.powi(2)) / 2.0).sqrt(),
        n,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use cogmap_core::angle::wrap_2pi;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;
    use std::f64::consts::{PI, TAU};

    const FRAME: NeuralFrame = NeuralFrame { grid_spacing_m: 0.5, theta_rot_rad: 0.3, lattice: Lattice::Square };
    const HEX: NeuralFrame = NeuralFrame { grid_spacing_m: 0.5, theta_rot_rad: 0.3, lattice: Lattice::Hexagonal };

    fn poses(rng: &mut ChaCha8Rng, n: usize) -> Vec<Pose2> {
        (0..n).map(|_| Pose2::new(rng.gen_range(-3.0..3.0), rng.gen_range(-2.0..2.0), rng.gen_range(-PI..PI))).collect()
    }

    #[test]
    fn a_perfectly_coherent_field_has_zero_residual() {
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let at = poses(&mut rng, 500);
        let hd: Vec<f64> = at.iter().map(|p| wrap_2pi(p.theta + 1.0)).collect();
        let grid: Vec<[f64; 2]> = at
            .iter()
            .map(|p| {
                let [a, b] = FRAME.phase_of(p.x, p.y);
                [wrap_2pi(a + 2.0), wrap_2pi(b - 0.5)]
            })
            .collect();
        let c = coherence(&hd, &grid, &at, &FRAME).unwrap();
        assert!(c.hd_rad < 1e-9 && c.grid_rad < 1e-9, "{c:?}");
        assert_eq!(c.n, 500);
    }

    #[test]
    fn a_scrambled_field_has_the_uniform_residual() {
        let mut rng = ChaCha8Rng::seed_from_u64(2);
        let at = poses(&mut rng, 20_000);
        let hd: Vec<f64> = at.iter().map(|_| rng.gen_range(0.0..TAU)).collect();
        let grid: Vec<[f64; 2]> = at.iter().map(|_| [rng.gen_range(0.0..TAU), rng.gen_range(0.0..TAU)]).collect();
        let c = coherence(&hd, &grid, &at, &FRAME).unwrap();
        let uniform = PI / 3f64.sqrt();
        for r in [c.hd_rad, c.grid_x_rad, c.grid_y_rad, c.grid_rad] {
            assert!((r - uniform).abs() < 0.03, "{r} vs {uniform}");
        }
    }

    #[test]
    fn small_phase_noise_gives_its_standard_deviation() {
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let at = poses(&mut rng, 20_000);
        let noise = rand_distr::Normal::new(0.0, 0.1).unwrap();
        let hd: Vec<f64> = at.iter().map(|p| wrap_2pi(p.theta + rng.sample(noise))).collect();
        let grid: Vec<[f64; 2]> = at
            .iter()
            .map(|p| {
                let [a, b] = FRAME.phase_of(p.x, p.y);
                [wrap_2pi(a + rng.sample(noise)), wrap_2pi(b + rng.sample(noise))]
            })
            .collect();
        let c = coherence(&hd, &grid, &at, &FRAME).unwrap();
        assert!((c.hd_rad - 0.1).abs() < 0.005 && (c.grid_rad - 0.1).abs() < 0.005, "{c:?}");
    }

    #[test]
    fn the_same_position_error_gives_the_same_residual_on_both_lattices() {
        // phases that follow positions perturbed by 4 mm of isotropic noise per axis: the residual is
        // 4 mm for both lattices and both spacings, the phases' frame rotated or not
        let mut rng = ChaCha8Rng::seed_from_u64(6);
        let at = poses(&mut rng, 20_000);
        let hd: Vec<f64> = at.iter().map(|p| p.theta).collect();
        let noise = rand_distr::Normal::new(0.0, 0.004).unwrap();
        let moved: Vec<[f64; 2]> = at.iter().map(|p| [p.x + rng.sample(noise), p.y + rng.sample(noise)]).collect();
        let mut residuals = Vec::new();
        for lattice in [Lattice::Square, Lattice::Hexagonal] {
            for (grid_spacing_m, theta_rot_rad) in [(0.5, 0.0), (0.5, 0.3), (1.0, 0.0)] {
                let frame = NeuralFrame { grid_spacing_m, theta_rot_rad, lattice };
                let grid: Vec<[f64; 2]> = moved.iter().map(|q| lattice.wrap(frame.phase_of(q[0], q[1]))).collect();
                let c = coherence(&hd, &grid, &at, &frame).unwrap();
                residuals.push(c.grid_residual_m(grid_spacing_m));
            }
        }
        for r in &residuals {
            assert!((r - 0.004).abs() < 0.0001, "{residuals:?}");
        }
    }

    #[test]
    fn hexagonal_coherence_uses_the_minimum_image() {
        let mut rng = ChaCha8Rng::seed_from_u64(4);
        let at = poses(&mut rng, 20_000);
        let hd: Vec<f64> = at.iter().map(|p| p.theta).collect();
        // coherent on the twisted torus: phases B⁻¹·v_scale·R·p plus an offset plus 0.1 rad of metric noise
        let noise = rand_distr::Normal::new(0.0, 0.1).unwrap();
        let grid: Vec<[f64; 2]> = at
            .iter()
            .map(|p| {
                let [a, b] = HEX.phase_of(p.x, p.y);
                let n = Lattice::Hexagonal.to_phase([rng.sample(noise), rng.sample(noise)]);
                [wrap_2pi(a + 3.0 + n[0]), wrap_2pi(b + 1.0 + n[1])]
            })
            .collect();
        let c = coherence(&hd, &grid, &at, &HEX).unwrap();
        assert!((c.grid_x_rad - 0.1).abs() < 0.005 && (c.grid_y_rad - 0.1).abs() < 0.005, "{c:?}");
        // the same phases read on the square torus are far from coherent
        let sq = coherence(&hd, &grid, &at, &FRAME).unwrap();
        assert!(sq.grid_rad > 1.0, "{sq:?}");
        // scrambled: a uniform point of the hexagon, π·√(5/18) per axis
        let grid: Vec<[f64; 2]> = at.iter().map(|_| [rng.gen_range(0.0..TAU), rng.gen_range(0.0..TAU)]).collect();
        let c = coherence(&hd, &grid, &at, &HEX).unwrap();
        assert!((c.grid_rad - PI * (5.0f64 / 18.0).sqrt()).abs() < 0.03, "{c:?}");
    }
}
