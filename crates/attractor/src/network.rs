//! One network of the Bayesian attractor model: an integrator cell and a calibration cell on a ring.
//!
//! The HD network is one ring; the grid torus is two rings, one per axis (Eq. (7) of Zeng et al. is a
//! product of two independent Gaussians, so each axis follows Eqs. (2)–(6) on its own).
use cogmap_core::angle::{fuse, signed_delta, wrap_2pi};
use serde::{Deserialize, Serialize};

/// A Gaussian bump on the ring (Eq. (1) of Zeng et al.): mean `μ` and weight `w = 1/σ²`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Cell {
    /// Mean `μ`, rad in `[0, 2π)`.
    pub mu: f64,
    /// Weight (precision) `w = 1/σ²`, 1/rad², `> 0`.
    pub w: f64,
}

impl Cell {
    /// Firing of this bump at phase `x` relative to its peak: `exp(−w·d²/2)`, `d` the wrapped distance.
    pub fn firing(&self, x: f64) -> f64 {
        let d = signed_delta(self.mu, x);
        (-0.5 * self.w * d * d).exp()
    }
}

/// An integrator cell (path integration, "where the robot is") and a calibration cell (visual cues)
/// on one ring, after §2.1 of Zeng et al.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Network {
    /// The integrator cell: carries the phase estimate between views.
    pub integrator: Cell,
    /// The calibration cell: receives the energy injected by familiar views.
    pub calibration: Cell,
}

impl Network {
    /// A network at `phase` (both means), with all energy `energy` in the integrator and `floor` in the
    /// calibration cell.
    pub fn new(phase: f64, energy: f64, floor: f64) -> Network {
        let mu = wrap_2pi(phase);
        Network { integrator: Cell { mu, w: energy }, calibration: Cell { mu, w: floor } }
    }

    /// Global inhibition, Eq. (2) of Zeng et al.:
    /// ```text
    /// w_cc = w_inte + w_cali,   w_inte ← E·w_inte/w_cc,   w_cali ← E·w_cali/w_cc
    /// ```
    /// Afterwards `w_inte + w_cali = E`.
    pub fn global_inhibition(&mut self, energy: f64) {
        let w_cc = self.integrator.w + self.calibration.w;
        self.integrator.w = energy * self.integrator.w / w_cc;
        self.calibration.w = energy * self.calibration.w / w_cc;
    }

    /// Mutual inhibition, Eq. (3) of Zeng et al., from the previous weights, clamped at `floor`:
    /// ```text
    /// w_inte ← max(w_inte − Δ_inte·w_cali, floor),   w_cali ← max(w_cali − Δ_cali·w_inte, floor)
    /// ```
    pub fn mutual_inhibition(&mut self, delta_inte: f64, delta_cali: f64, floor: f64) {
        let (wi, wc) = (self.integrator.w, self.calibration.w);
        self.integrator.w = (wi - delta_inte * wc).max(floor);
        self.calibration.w = (wc - delta_cali * wi).max(floor);
    }

    /// Path integration, Eq. (4) of Zeng et al.: both means shift by `delta = ν·Δt` (rad) without
    /// deforming the bumps, `μ ← mod(μ + delta, 2π)`.
    pub fn path_integrate(&mut self, delta: f64) {
        self.integrator.mu = wrap_2pi(self.integrator.mu + delta);
        self.calibration.mu = wrap_2pi(self.calibration.mu + delta);
    }

    /// Energy injection into the calibration cell, Eq. (5) of Zeng et al., with the weighted mean taken
    /// on the circle ([`fuse`]):
    /// ```text
    /// w_cali ← w_cali + w_inject,   μ_cali ← circmean(μ_cali, w_cali; μ_inject, w_inject)
    /// ```
    /// A non-positive or non-finite `w_inject` or `mu_inject` changes nothing.
    pub fn inject(&mut self, mu_inject: f64, w_inject: f64) {
        if !(w_inject > 0.0 && w_inject.is_finite() && mu_inject.is_finite()) {
            return;
        }
        self.calibration.mu = fuse(self.calibration.mu, self.calibration.w, mu_inject, w_inject);
        self.calibration.w += w_inject;
    }

    /// The phase estimate `μ_cc` of Eq. (6) of Zeng et al.: the circular weighted mean of the two cells
    /// (weight `w_cc = w_inte + w_cali`).
    pub fn estimate(&self) -> f64 {
        fuse(self.integrator.mu, self.integrator.w, self.calibration.mu, self.calibration.w)
    }

    /// The familiarity test of Eq. (6) of Zeng et al.: `Some(μ_cc)` if `|μ_cc − μ_cali| < threshold`
    /// (wrapped), i.e. the robot is in a familiar place, else `None`.
    pub fn familiar(&self, threshold: f64) -> Option<f64> {
        let mu_cc = self.estimate();
        (signed_delta(mu_cc, self.calibration.mu).abs() < threshold).then_some(mu_cc)
    }

    /// The familiarity decision of Eq. (6) of Zeng et al.: if `|μ_cc − μ_cali| < threshold` (wrapped),
    /// the robot is in a familiar place and `μ_inte ← μ_cc`. Returns whether it was.
    pub fn calibrate(&mut self, threshold: f64) -> bool {
        let familiar = self.familiar(threshold);
        if let Some(mu_cc) = familiar {
            self.integrator.mu = mu_cc;
        }
        familiar.is_some()
    }

    /// The assignment of Eq. (6) in a familiar place: `μ_inte ← μ_cc`. With `absorb`, the integrator
    /// also takes the calibration cell's evidence (`w_inte ← w_inte + w_cali − floor`,
    /// `w_cali ← floor`, `μ_cali ← μ_cc`), the Bayesian update of the fused estimate; see
    /// [`crate::Params::familiar_absorbs_calibration`].
    pub fn accept(&mut self, mu_cc: f64, absorb: bool, floor: f64) {
        self.integrator.mu = mu_cc;
        if absorb {
            self.integrator.w += (self.calibration.w - floor).max(0.0);
            self.calibration = Cell { mu: mu_cc, w: floor.min(self.calibration.w) };
        }
    }

    /// Shifts both means by `delta` rad (the network following a corrected map).
    pub fn shift(&mut self, delta: f64) {
        self.path_integrate(delta);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::{PI, TAU};

    #[test]
    fn global_inhibition_keeps_energy() {
        let mut n = Network::new(0.0, 37.0, 3.0);
        n.global_inhibition(100.0);
        assert!((n.integrator.w + n.calibration.w - 100.0).abs() < 1e-12);
        assert!((n.integrator.w - 92.5).abs() < 1e-12);
        n.inject(0.3, 355.0);
        n.global_inhibition(100.0);
        assert!((n.integrator.w + n.calibration.w - 100.0).abs() < 1e-12);
        // ratio preserved: 92.5 : 362.5
        assert!((n.integrator.w - 100.0 * 92.5 / 455.0).abs() < 1e-9);
    }

    #[test]
    fn mutual_inhibition_uses_previous_weights_and_floor() {
        let mut n = Network::new(0.0, 80.0, 20.0);
        n.mutual_inhibition(0.002, 0.2, 1e-3);
        assert!((n.integrator.w - (80.0 - 0.002 * 20.0)).abs() < 1e-12);
        assert!((n.calibration.w - (20.0 - 0.2 * 80.0)).abs() < 1e-12);
        n.mutual_inhibition(0.002, 0.2, 1e-3);
        assert_eq!(n.calibration.w, 1e-3);
    }

    #[test]
    fn path_integration_wraps() {
        let mut n = Network::new(TAU - 0.1, 100.0, 1e-3);
        n.path_integrate(0.3);
        assert!((n.integrator.mu - 0.2).abs() < 1e-12);
        assert!((n.calibration.mu - 0.2).abs() < 1e-12);
        n.path_integrate(-0.5);
        assert!((n.integrator.mu - (TAU - 0.3)).abs() < 1e-12);
    }

    #[test]
    fn injection_pulls_calibration_by_weight() {
        // w_cali = 100, inject 300 at +0.2 rad: the circular mean of (0, 100) and (0.2, 300).
        let mut n = Network::new(0.0, 100.0, 100.0);
        n.inject(0.2, 300.0);
        let expected = (300.0 * 0.2f64.sin()).atan2(100.0 + 300.0 * 0.2f64.cos());
        assert!((n.calibration.mu - expected).abs() < 1e-12);
        // close to the linear weighted mean 0.15
        assert!((n.calibration.mu - 0.15).abs() < 1e-3, "{}", n.calibration.mu);
        assert_eq!(n.calibration.w, 400.0);
        assert_eq!(n.integrator.mu, 0.0);
        // across the wrap: (6.2, 1) and (0.1, 1) average near 0, not π
        let mut n = Network::new(TAU - 0.1, 100.0, 1.0);
        n.inject(0.1, 1.0);
        assert!(signed_delta(0.0, n.calibration.mu).abs() < 1e-9);
        // a non-finite injection is ignored
        n.inject(f64::NAN, 10.0);
        assert_eq!(n.calibration.w, 2.0);
    }

    #[test]
    fn familiarity_threshold_switches_integrator() {
        // integrator 80 at 0, calibration 320 at 0.4: μ_cc = 0.32 (≈), |μ_cc − μ_cali| ≈ 0.08 < 0.5
        let mut n = Network { integrator: Cell { mu: 0.0, w: 80.0 }, calibration: Cell { mu: 0.4, w: 320.0 } };
        let mu_cc = n.estimate();
        assert!((mu_cc - 0.32).abs() < 2e-3, "{mu_cc}");
        assert!(n.calibrate(0.5));
        assert_eq!(n.integrator.mu, mu_cc);
        // a conflict: calibration at π with a weak weight, μ_cc stays near 0, |μ_cc − μ_cali| ≈ π
        let mut n = Network { integrator: Cell { mu: 0.0, w: 80.0 }, calibration: Cell { mu: PI, w: 20.0 } };
        assert!(!n.calibrate(0.5));
        assert_eq!(n.integrator.mu, 0.0);
        // threshold boundary: integrator 50 at 0, calibration 50 at 1.2 ⇒ μ_cc = 0.6, gap 0.6
        let mut n = Network { integrator: Cell { mu: 0.0, w: 50.0 }, calibration: Cell { mu: 1.2, w: 50.0 } };
        assert!(!n.calibrate(0.55));
        assert!(n.calibrate(0.65));
        assert!((n.integrator.mu - 0.6).abs() < 1e-12);
    }
}
