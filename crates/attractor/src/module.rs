//! One grid module: a torus of two rings on a [`Lattice`], with its own spacing, orientation,
//! integrator and calibration cells (Eqs. (2)–(7) of Zeng et al. on the torus).
//!
//! The attractor runs one module (the paper) or several, all fed by the same HD ring and odometry and
//! all corrected from the same map ([`crate::Params::grid_modules`]).
use crate::{Lattice, Network};
use cogmap_core::angle::{signed_delta, wrap_2pi};
use serde::{Deserialize, Serialize};
use std::f64::consts::TAU;

/// Spacing and orientation of one further grid module ([`crate::Params::grid_modules`]).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct ModuleSpec {
    /// Grid spacing `λ` of the module. Unit: m.
    pub spacing_m: f64,
    /// Rotation `θ_rot` from the experience-map frame to the module's neural frame. Unit: rad
    /// (default: `0.0`).
    #[serde(default)]
    pub theta_rot_rad: f64,
}

/// The stored phases of one grid module for one experience or view: at creation and after the latest
/// correction, rad in `[0, 2π)`.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct ModulePhases {
    /// Phase `φ'` at creation ("locally anchored").
    pub created: [f64; 2],
    /// Phase `φ` after the latest correction ("globally coherent").
    pub corrected: [f64; 2],
}

impl ModulePhases {
    /// Created and corrected at `phase`.
    pub fn at(phase: [f64; 2]) -> ModulePhases {
        ModulePhases { created: phase, corrected: phase }
    }

    /// `corrected = created + offset` (wrapped), always from the creation-time phase (Eq. (11)).
    pub fn correct(&mut self, offset: [f64; 2]) {
        self.corrected = [wrap_2pi(self.created[0] + offset[0]), wrap_2pi(self.created[1] + offset[1])];
    }

    /// The correction so far, `corrected − created` (per-axis wrap).
    pub fn offset(&self) -> [f64; 2] {
        [signed_delta(self.created[0], self.corrected[0]), signed_delta(self.created[1], self.corrected[1])]
    }
}

/// How far each grid module's current phase is from a loop closure's matched experience, at the
/// moment the attractor decides the closure (before it is set onto the experience): the residue
/// check of a closure. The first module always agrees (the decision uses it); a further module that
/// disagrees says the robot is a whole number of the first module's spacings away from the matched
/// place.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ClosureCheck {
    /// Stamp of the CREATE_EDGE action.
    pub stamp: cogmap_core::Stamp,
    /// The experience the robot was at.
    pub src_id: u32,
    /// The matched experience.
    pub dest_id: u32,
    /// Per module (the first included), the lattice distance between the module's phase and the
    /// matched experience's corrected phase, in metres (`distance/v_scale`).
    pub disagreement_m: Vec<f64>,
}

/// A grid module's torus: two [`Network`]s `[x, y]` on a [`Lattice`], with the gain `v_scale = 2π/λ`
/// and rotation `θ_rot` of its neural frame.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct GridModule {
    /// The lattice the torus tiles space with.
    pub lattice: Lattice,
    /// Spacing `λ`, m.
    pub spacing_m: f64,
    /// Rotation `θ_rot`, rad.
    pub theta_rot_rad: f64,
    /// The two rings, `[x, y]` in phase coordinates.
    pub net: [Network; 2],
}

impl GridModule {
    /// A module at `phase` with all energy `energy` in the integrators and `floor` in the calibration
    /// cells.
    pub fn new(lattice: Lattice, spec: ModuleSpec, phase: [f64; 2], energy: f64, floor: f64) -> GridModule {
        GridModule {
            lattice,
            spacing_m: spec.spacing_m,
            theta_rot_rad: spec.theta_rot_rad,
            net: [Network::new(phase[0], energy, floor), Network::new(phase[1], energy, floor)],
        }
    }

    /// The velocity gain `v_scale = 2π/λ`, rad of phase per metre.
    pub fn v_scale(&self) -> f64 {
        TAU / self.spacing_m
    }

    /// The phase change of a map displacement `(dx, dy)` (m), not wrapped: the lattice's phase
    /// coordinates of `v_scale·R(θ_rot)·(dx, dy)` (path integration, Eq. (4), and the grid correction,
    /// Eq. (11)).
    pub fn phase_of(&self, dx: f64, dy: f64) -> [f64; 2] {
        let k = self.v_scale();
        let (s, c) = self.theta_rot_rad.sin_cos();
        self.lattice.to_phase([k * (c * dx - s * dy), k * (s * dx + c * dy)])
    }

    /// The phase step of moving `dist` metres along map heading `heading` (rad), not wrapped.
    pub fn step_of(&self, dist: f64, heading: f64) -> [f64; 2] {
        let d = dist * self.v_scale();
        let (mx, my) = (d * heading.cos(), d * heading.sin());
        let (s, c) = self.theta_rot_rad.sin_cos();
        self.lattice.to_phase([c * mx - s * my, s * mx + c * my])
    }

    /// Global inhibition (Eq. (2)), mutual inhibition (Eq. (3)) and path integration by `delta`
    /// (Eq. (4)) on both rings.
    pub fn integrate(&mut self, delta: [f64; 2], energy: f64, delta_inte: f64, delta_cali: f64, floor: f64) {
        for (net, d) in self.net.iter_mut().zip(delta) {
            net.global_inhibition(energy);
            net.mutual_inhibition(delta_inte, delta_cali, floor);
            net.path_integrate(d);
        }
    }

    /// Energy injection (Eq. (5)) of weight `w` at phase `mu`, the mean taken on the lattice
    /// ([`Lattice::fuse`]). A non-positive or non-finite `w` or `mu` changes nothing.
    pub fn inject(&mut self, mu: [f64; 2], w: f64) {
        match self.lattice {
            Lattice::Square => {
                self.net[0].inject(mu[0], w);
                self.net[1].inject(mu[1], w);
            }
            Lattice::Hexagonal => {
                if !(w > 0.0 && w.is_finite() && mu.iter().all(|m| m.is_finite())) {
                    return;
                }
                let cali = self.calibration();
                let fused = self.lattice.fuse(cali, self.net[0].calibration.w, mu, w);
                for (net, m) in self.net.iter_mut().zip(fused) {
                    net.calibration.mu = m;
                    net.calibration.w += w;
                }
            }
        }
    }

    /// The integrator means, the module's phase `[φx, φy]`.
    pub fn phase(&self) -> [f64; 2] {
        [self.net[0].integrator.mu, self.net[1].integrator.mu]
    }

    /// The calibration cells' means.
    pub fn calibration(&self) -> [f64; 2] {
        [self.net[0].calibration.mu, self.net[1].calibration.mu]
    }

    /// The phase estimate `μ_cc` of Eq. (6): the weighted mean of integrator and calibration cell on
    /// the lattice (both rings carry the same weights, they receive the same inhibition and
    /// injections).
    pub fn estimate(&self) -> [f64; 2] {
        match self.lattice {
            Lattice::Square => [self.net[0].estimate(), self.net[1].estimate()],
            Lattice::Hexagonal => {
                let [x, _] = &self.net;
                self.lattice.fuse(self.phase(), x.integrator.w, self.calibration(), x.calibration.w)
            }
        }
    }

    /// The familiarity test of Eq. (6) on the torus: `Some(μ_cc)` if the lattice distance
    /// `‖μ_cc − μ_cali‖` is below `threshold`. One decision for the torus, not one per axis.
    pub fn familiar(&self, threshold: f64) -> Option<[f64; 2]> {
        let mu_cc = self.estimate();
        (self.lattice.distance(mu_cc, self.calibration()) < threshold).then_some(mu_cc)
    }

    /// The assignment of Eq. (6) in a familiar place on both rings ([`Network::accept`]).
    pub fn accept(&mut self, mu_cc: [f64; 2], absorb: bool, floor: f64) {
        self.net[0].accept(mu_cc[0], absorb, floor);
        self.net[1].accept(mu_cc[1], absorb, floor);
    }

    /// Shifts every mean by `delta` (the module following a corrected map or a loop closure).
    pub fn shift(&mut self, delta: [f64; 2]) {
        self.net[0].shift(delta[0]);
        self.net[1].shift(delta[1]);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::PI;

    #[test]
    fn a_hexagonal_module_returns_to_its_phase_after_a_lattice_step() {
        let spec = ModuleSpec { spacing_m: 0.5, theta_rot_rad: 0.0 };
        let m = GridModule::new(Lattice::Hexagonal, spec, [0.0, 0.0], 100.0, 1e-3);
        // 0.5 m at 60°: one turn of φy, back at phase 0; 0.5 m at 90°: 0.259 m from the lattice
        let p = m.lattice.wrap(m.step_of(0.5, PI / 3.0));
        assert!(m.lattice.distance(p, [0.0, 0.0]) < 1e-9, "{p:?}");
        let p = m.lattice.wrap(m.step_of(0.5, PI / 2.0));
        assert!((m.lattice.distance(p, [0.0, 0.0]) / m.v_scale() - 0.2588).abs() < 1e-4);
        // the same displacement as a map difference gives the same phase (Eq. (4) = Eq. (11))
        let q = m.phase_of(0.3 * 0.7f64.cos(), 0.3 * 0.7f64.sin());
        let r = m.step_of(0.3, 0.7);
        assert!((q[0] - r[0]).abs() < 1e-12 && (q[1] - r[1]).abs() < 1e-12);
    }

    #[test]
    fn hexagonal_familiarity_uses_the_lattice_distance() {
        let spec = ModuleSpec { spacing_m: 0.5, theta_rot_rad: 0.0 };
        let mut m = GridModule::new(Lattice::Hexagonal, spec, [0.3, 0.3], 50.0, 50.0);
        // calibration at (0.3 + 2π − 0.4, 0.3 + 0.4): per-axis wrap (−0.4, 0.4), metric (−0.2, 0.35)
        m.net[0].calibration.mu = 0.3 + TAU - 0.4;
        m.net[1].calibration.mu = 0.7;
        let gap = m.lattice.distance(m.phase(), m.calibration());
        assert!((gap - 0.4).abs() < 1e-12, "{gap}"); // |(−0.4 + 0.2, 0.4·√3/2)| = 0.4
                                                     // equal weights: μ_cc halfway, 0.2 from the calibration cell
        assert!(m.familiar(0.19).is_none());
        let mu_cc = m.familiar(0.21).unwrap_or_default();
        assert!((m.lattice.distance(mu_cc, m.phase()) - 0.2).abs() < 1e-12);
        // on the square torus the same phases are 0.566 apart
        let mut s = m;
        s.lattice = Lattice::Square;
        assert!((s.lattice.distance(s.phase(), s.calibration()) - 0.4 * 2f64.sqrt()).abs() < 1e-12);
        m.accept(mu_cc, true, 1e-3);
        assert_eq!(m.phase(), mu_cc);
    }

    #[test]
    fn torus_familiarity_is_one_decision() {
        // gaps 0.3 on x and 0.4 on y: each below 0.45, but the torus distance 0.5 is not
        let spec = ModuleSpec { spacing_m: 0.5, theta_rot_rad: 0.0 };
        let mut m = GridModule::new(Lattice::Square, spec, [0.0, 0.0], 50.0, 50.0);
        m.net[0].calibration.mu = 0.6;
        m.net[1].calibration.mu = 0.8;
        assert!(m.familiar(0.45).is_none());
        let mu_cc = m.familiar(0.55).unwrap_or_default();
        assert!((mu_cc[0] - 0.3).abs() < 1e-12 && (mu_cc[1] - 0.4).abs() < 1e-12, "{mu_cc:?}");
    }
}
