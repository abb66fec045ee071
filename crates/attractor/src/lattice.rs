//! The lattice a grid module's torus tiles space with: square (the paper) or hexagonal.
//!
//! Both lattices keep the network on the square torus `[0, 2π)²` of two rings (Eq. (7) of Zeng et al.).
//! They differ in how a displacement of the neural frame enters the phase and in which phase
//! differences are "near":
//!
//! - [`Lattice::Square`]: phase = displacement (`v_scale·R(θ_rot)·Δp`), the wrap of each axis is the
//!   torus distance. A cell fires on a square lattice of spacing `λ` (the paper's model).
//! - [`Lattice::Hexagonal`]: the twisted-torus construction. The displacement is written in the 60°
//!   basis `B = [[1, ½], [0, √3/2]]`, phase = `B⁻¹·(v_scale·R(θ_rot)·Δp)`, so one turn of `φx` is the
//!   step `λ·(1, 0)` and one turn of `φy` the step `λ·(½, √3/2)`: a cell fires on a hexagonal lattice of
//!   spacing `λ`. The distance of two phases is the metric length `|B·Δφ|` of the nearest of the
//!   seven images `Δφ − 2π·k`, `k ∈ {0, ±(1,0), ±(0,1), ±(1,−1)}` (the hexagon's six neighbours and
//!   itself), not the square wrap.
//!
//! Every place that compares, averages, decodes or corrects grid phases goes through a [`Lattice`]:
//! path integration (Eq. (4)) and the correction (Eq. (11)) through [`Lattice::to_phase`], energy
//! injection (Eq. (5)) and the estimate `μ_cc` through [`Lattice::fuse`], the familiarity decision
//! (Eq. (6)) and the experience distance through [`Lattice::distance`].
use cogmap_core::angle::{fuse, signed_delta, wrap_2pi};
use serde::{Deserialize, Serialize};
use std::f64::consts::TAU;

/// `√3/2`.
const S3_2: f64 = 0.866_025_403_784_438_6;

/// The lattice of a grid module (see the module docs).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum Lattice {
    /// The untwisted torus of the paper: square firing fields.
    #[default]
    Square,
    /// The twisted torus: velocity integrated in a 60° basis, hexagonal firing fields.
    Hexagonal,
}

/// The lattice images tried by the minimum-image distance, in units of `2π` per phase axis.
const IMAGES: [[f64; 2]; 7] = [[0.0, 0.0], [1.0, 0.0], [-1.0, 0.0], [0.0, 1.0], [0.0, -1.0], [1.0, -1.0], [-1.0, 1.0]];

impl Lattice {
    /// Phase coordinates of a neural-frame displacement `d = v_scale·R(θ_rot)·Δp` (rad, not wrapped):
    /// `d` itself on the square lattice, `B⁻¹·d = (dx − dy/√3, 2dy/√3)` on the hexagonal one.
    pub fn to_phase(self, d: [f64; 2]) -> [f64; 2] {
        match self {
            Lattice::Square => d,
            Lattice::Hexagonal => [d[0] - d[1] / (2.0 * S3_2), d[1] / S3_2],
        }
    }

    /// The neural-frame displacement of phase coordinates `phi` (the inverse of [`Lattice::to_phase`]):
    /// `phi` on the square lattice, `B·phi = (φx + φy/2, √3/2·φy)` on the hexagonal one.
    pub fn to_metric(self, phi: [f64; 2]) -> [f64; 2] {
        match self {
            Lattice::Square => phi,
            Lattice::Hexagonal => [phi[0] + 0.5 * phi[1], S3_2 * phi[1]],
        }
    }

    /// Both axes wrapped into `[0, 2π)` (the torus is the same square torus for both lattices).
    pub fn wrap(self, phi: [f64; 2]) -> [f64; 2] {
        [wrap_2pi(phi[0]), wrap_2pi(phi[1])]
    }

    /// The minimum-image difference `to − from` in phase coordinates: per-axis wrapped on the square
    /// lattice; on the hexagonal one the image (of the seven around the per-axis wrap) whose metric
    /// length `|B·Δφ|` is smallest.
    pub fn delta(self, from: [f64; 2], to: [f64; 2]) -> [f64; 2] {
        let d = [signed_delta(from[0], to[0]), signed_delta(from[1], to[1])];
        match self {
            Lattice::Square => d,
            Lattice::Hexagonal => {
                let mut best = d;
                let mut best_len = f64::INFINITY;
                for k in IMAGES {
                    let c = [d[0] - TAU * k[0], d[1] - TAU * k[1]];
                    let m = self.to_metric(c);
                    let len = m[0] * m[0] + m[1] * m[1];
                    if len < best_len {
                        best_len = len;
                        best = c;
                    }
                }
                best
            }
        }
    }

    /// The minimum-image metric difference `B·delta(from, to)` (rad of phase along the neural frame's
    /// axes; a full spacing `λ` is `2π`).
    pub fn metric_delta(self, from: [f64; 2], to: [f64; 2]) -> [f64; 2] {
        self.to_metric(self.delta(from, to))
    }

    /// The lattice's minimum-image distance between two phases, rad (`hypot` of the per-axis wraps on
    /// the square lattice; a full spacing is `2π`).
    pub fn distance(self, from: [f64; 2], to: [f64; 2]) -> f64 {
        let m = self.metric_delta(from, to);
        m[0].hypot(m[1])
    }

    /// Weighted mean of two phases on the torus (the Gaussian fusion of Eqs. (5) and (6)): per-axis
    /// circular means on the square lattice (as the HD ring), and on the hexagonal lattice the point
    /// `wb/(wa + wb)` of the way along the minimum-image difference from `a` to `b`. `a` when the
    /// weights are not positive.
    pub fn fuse(self, a: [f64; 2], wa: f64, b: [f64; 2], wb: f64) -> [f64; 2] {
        match self {
            Lattice::Square => [fuse(a[0], wa, b[0], wb), fuse(a[1], wa, b[1], wb)],
            Lattice::Hexagonal => {
                let total = wa + wb;
                if total.is_nan() || total <= 0.0 {
                    return self.wrap(a);
                }
                let d = self.delta(a, b);
                let f = wb / total;
                self.wrap([a[0] + f * d[0], a[1] + f * d[1]])
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::PI;

    #[test]
    fn the_hexagonal_basis_maps_lattice_steps_onto_whole_turns() {
        let h = Lattice::Hexagonal;
        // the step λ·(1, 0) is one turn of φx; λ·(½, √3/2) one turn of φy; λ·(−½, √3/2) one turn of φy
        // less one of φx: the six nearest neighbours of a hexagonal lattice all map to phase 0
        for (d, k) in [([TAU, 0.0], [1.0, 0.0]), ([PI, TAU * S3_2], [0.0, 1.0]), ([-PI, TAU * S3_2], [-1.0, 1.0])] {
            let p = h.to_phase(d);
            assert!((p[0] - TAU * k[0]).abs() < 1e-12 && (p[1] - TAU * k[1]).abs() < 1e-12, "{d:?} -> {p:?}");
            let back = h.to_metric(p);
            assert!((back[0] - d[0]).abs() < 1e-12 && (back[1] - d[1]).abs() < 1e-12);
            assert!(h.distance([0.0, 0.0], h.wrap(p)) < 1e-9);
        }
        // a 90° step of one spacing is not a lattice vector: (0, λ) ⇒ φ = (−2π/√3, 4π/√3) ≡ ...
        let p = h.to_phase([0.0, TAU]);
        assert!((p[0] + TAU / 3f64.sqrt()).abs() < 1e-12 && (p[1] - 2.0 * TAU / 3f64.sqrt()).abs() < 1e-12);
        // ... whose nearest image is λ·(0, 1) − λ·(½, √3/2) = λ·(−½, 0.134): 0.518 λ away
        let d = h.distance([0.0, 0.0], h.wrap(p));
        assert!((d - TAU * (0.25f64 + (1.0 - S3_2).powi(2)).sqrt()).abs() < 1e-9, "{d}");
        // square: identity, and the 90° step is a lattice vector
        assert_eq!(Lattice::Square.to_phase([0.3, -0.2]), [0.3, -0.2]);
        assert!(Lattice::Square.distance([0.0, 0.0], Lattice::Square.wrap([0.0, TAU])) < 1e-12);
    }

    #[test]
    fn minimum_image_distance_takes_the_nearest_of_seven_images() {
        let h = Lattice::Hexagonal;
        // φ = (π, π) per-axis wrapped is B·(π, π) = (1.5π, 0.866π), length 1.732π; its nearest image
        // (π, π) − 2π·(1, 0) = (−π, π) has B·(−π, π) = (−0.5π, 0.866π), length π
        assert!((h.distance([0.0, 0.0], [PI, PI]) - PI).abs() < 1e-12);
        assert_eq!(h.delta([0.0, 0.0], [PI, PI]), [-PI, PI]);
        // the square torus's distance for the same phases is √2·π
        assert!((Lattice::Square.distance([0.0, 0.0], [PI, PI]) - PI * 2f64.sqrt()).abs() < 1e-12);
        // no point is farther than the hexagon's circumradius 2π/√3 from the lattice, and every
        // distance is symmetric and at most the square wrap's metric length
        let mut worst: f64 = 0.0;
        for i in 0..60 {
            for j in 0..60 {
                let p = [TAU * i as f64 / 60.0, TAU * j as f64 / 60.0];
                let q = [0.7, 5.1];
                let d = h.distance(q, p);
                assert!((d - h.distance(p, q)).abs() < 1e-9);
                let plain = h.to_metric([signed_delta(q[0], p[0]), signed_delta(q[1], p[1])]);
                assert!(d <= plain[0].hypot(plain[1]) + 1e-12);
                worst = worst.max(h.distance([0.0, 0.0], p));
            }
        }
        assert!(worst <= TAU / 3f64.sqrt() + 1e-9 && worst > 0.97 * TAU / 3f64.sqrt(), "{worst}");
    }

    #[test]
    fn fusion_follows_the_minimum_image() {
        let h = Lattice::Hexagonal;
        // a quarter of the way from (0, 0) to (π − 0.2, π − 0.6): on the minimum-image geodesic, which
        // leaves through the φx wrap (image (−π − 0.2, π − 0.6), length 2.83 rad, not 4.31)
        let (a, b) = ([0.0, 0.0], [PI - 0.2, PI - 0.6]);
        let full = h.distance(a, b);
        assert!((full - h.to_metric([-PI - 0.2, PI - 0.6]).iter().map(|v| v * v).sum::<f64>().sqrt()).abs() < 1e-12);
        let m = h.fuse(a, 3.0, b, 1.0);
        assert!((h.distance(a, m) - 0.25 * full).abs() < 1e-12 && (h.distance(m, b) - 0.75 * full).abs() < 1e-12);
        assert!(m[0] > PI, "{m:?}"); // moved down through 0 on φx
        assert_eq!(h.fuse([1.0, 2.0], 0.0, [3.0, 4.0], 0.0), [1.0, 2.0]);
        // square: per-axis circular means, as the HD ring
        // (0.1 and 6.2 − 2π = −0.083 average to 0.0084 across the wrap, not to π)
        let s = Lattice::Square.fuse([0.1, 6.2], 1.0, [6.2, 0.1], 1.0);
        let mid = (0.1 + 6.2 - TAU) / 2.0;
        assert!(Lattice::Square.distance(s, [mid, mid]) < 1e-9, "{s:?}");
    }
}
