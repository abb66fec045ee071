//! Firing rates of single HD and grid cells and the jet colormap of the paper's figures.
use cogmap_attractor::Lattice;
use serde::{Deserialize, Serialize};

/// A cell whose firing-rate map is drawn.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum Cell {
    /// HD cells with the given preferred directions `θ_c` (radians); a panel of several shows, at
    /// each experience, the largest of their rates (the paper's "HD cells at both 0 and π").
    Hd(Vec<f64>),
    /// The grid cell with preferred phase `(a, b)` on the torus (radians).
    Grid([f64; 2]),
}

/// Tuning widths of the drawn cells.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Tuning {
    /// Concentration `κ` of the HD tuning curve `exp(κ(cos(θ − θ_c) − 1))` (default: `4.0`, a
    /// half-width at half maximum of ≈ 34°).
    pub kappa: f64,
    /// Width `σ` of the grid tuning `exp(−(wrap(φx − a)² + wrap(φy − b)²)/(2σ²))`, radians of phase
    /// (default: `0.8`, fields about a quarter of the grid spacing across).
    pub sigma_rad: f64,
}

impl Default for Tuning {
    fn default() -> Self {
        Tuning { kappa: 4.0, sigma_rad: 0.8 }
    }
}

/// Rate of an HD cell preferring `theta_c` when the HD phase is `theta`: `exp(κ(cos(θ − θ_c) − 1))`,
/// 1 at the preferred direction.
pub fn hd_rate(theta: f64, theta_c: f64, kappa: f64) -> f64 {
    (kappa * ((theta - theta_c).cos() - 1.0)).exp()
}

pub use cogmap_eval::modules::grid_rate;

impl Cell {
    /// The cell's rate for an experience with HD phase `hd` and grid phase `grid` on `lattice`.
    pub fn rate(&self, hd: f64, grid: [f64; 2], lattice: Lattice, tuning: &Tuning) -> f64 {
        match self {
            Cell::Hd(prefs) => prefs.iter().map(|&c| hd_rate(hd, c, tuning.kappa)).fold(0.0, f64::max),
            Cell::Grid(ab) => grid_rate(grid, *ab, tuning.sigma_rad, lattice),
        }
    }

    /// A short name for titles, e.g. `HD 0, π` or `grid (π/2, π/2)`.
    pub fn name(&self) -> String {
        match self {
            Cell::Hd(prefs) => format!("HD {}", prefs.iter().map(|&a| pi_fraction(a)).collect::<Vec<_>>().join(", ")),
            Cell::Grid([a, b]) => format!("grid ({}, {})", pi_fraction(*a), pi_fraction(*b)),
        }
    }
}

/// `a` as a multiple of π in quarters (`0`, `π/2`, `3π/2`, `2π`), else in radians.
fn pi_fraction(a: f64) -> String {
    let q = a / (std::f64::consts::PI / 4.0);
    if (q - q.round()).abs() > 1e-9 {
        return format!("{a:.2}");
    }
    let q = q.round() as i64;
    let g = gcd(q.unsigned_abs(), 4) as i64;
    let (num, den) = (q / g.max(1), 4 / g.max(1));
    match (num, den) {
        (0, _) => "0".into(),
        (1, 1) => "π".into(),
        (n, 1) => format!("{n}π"),
        (1, d) => format!("π/{d}"),
        (n, d) => format!("{n}π/{d}"),
    }
}

fn gcd(a: u64, b: u64) -> u64 {
    if b == 0 {
        a
    } else {
        gcd(b, a % b)
    }
}

/// MATLAB's jet colormap: `v ∈ [0, 1]` from dark blue (silent) through cyan, yellow to dark red (peak).
pub fn jet(v: f64) -> [u8; 3] {
    let v = if v.is_finite() { v.clamp(0.0, 1.0) } else { 0.0 };
    let ch = |c: f64| ((1.5 - (4.0 * v - c).abs()).clamp(0.0, 1.0) * 255.0).round() as u8;
    [ch(3.0), ch(2.0), ch(1.0)]
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::PI;

    #[test]
    fn rates_peak_at_the_preferred_phase_and_wrap() {
        assert!((hd_rate(1.0, 1.0, 4.0) - 1.0).abs() < 1e-12);
        assert!((hd_rate(PI, 0.0, 4.0) - (-8.0f64).exp()).abs() < 1e-12);
        // Across the wrap: 6.25 → 0.05 is 0.05 + (2π − 6.25) ≈ 0.083 rad, not 6.2.
        let d = 0.05 + (std::f64::consts::TAU - 6.25);
        let expected = (-(2.0 * d * d) / (2.0 * 0.64)).exp();
        let sq = Lattice::Square;
        assert!((grid_rate([0.05, 6.25], [6.25, 0.05], 0.8, sq) - expected).abs() < 1e-12);
        assert!((grid_rate([PI, PI], [0.0, 0.0], 1.0, sq) - (-PI * PI).exp()).abs() < 1e-12);
        // hexagonal: (π, π) is π from the lattice (image (−π, π)), not √2·π
        assert!((grid_rate([PI, PI], [0.0, 0.0], 1.0, Lattice::Hexagonal) - (-PI * PI / 2.0).exp()).abs() < 1e-12);
        let two = Cell::Hd(vec![0.0, PI]);
        assert!((two.rate(PI, [0.0; 2], sq, &Tuning::default()) - 1.0).abs() < 1e-12);
        assert!(two.rate(PI / 2.0, [0.0; 2], sq, &Tuning::default()) < 0.02);
    }

    #[test]
    fn jet_runs_blue_to_red() {
        assert_eq!(jet(0.0), [0, 0, 128]);
        assert_eq!(jet(0.5), [128, 255, 128]);
        assert_eq!(jet(1.0), [128, 0, 0]);
        assert_eq!(jet(f64::NAN), jet(0.0));
    }

    #[test]
    fn names_in_fractions_of_pi() {
        assert_eq!(Cell::Hd(vec![0.0, PI]).name(), "HD 0, π");
        assert_eq!(Cell::Grid([1.5 * PI, 2.0 * PI]).name(), "grid (3π/2, 2π)");
        assert_eq!(Cell::Grid([PI / 2.0, 0.3]).name(), "grid (π/2, 0.30)");
    }
}
