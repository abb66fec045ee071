//! The attractor's parameters, one struct, `Default` = the iRat values.
use crate::{Lattice, ModuleSpec};
use serde::{Deserialize, Serialize};
use std::f64::consts::TAU;

/// Every constant of the Bayesian attractor network (Zeng et al., §2.1) and of OpenRatSLAM's experience
/// decision (`PosecellNetwork::get_action`), named as in the paper or in OpenRatSLAM's config.
///
/// `Default` gives the iRat values; the network constants start from a small model of Eqs. (2)–(6) on a drifting loop and were checked on
/// three scenarios (coherence = circular RMS residual of the phases against the map positions):
///
/// - `tests/scripted_loop.rs`: a 7 m loop driven five times with 20 Hz odometry 2–8 % long and a
///   1–8 % yaw-rate error plus bias, one view per 0.1 m (10 Hz), 0–5 % of views recalled at a wrong
///   place, a perfect optimiser that also moves the whole map by up to 5 cm at every optimisation.
///   Every lap after the first closes loops (~200 CREATE_EDGE per lap, none on the first, none false);
///   corrected grid phases 0.00–0.02 rad without false recalls and ≤ 0.10 rad with 5 % (locally
///   anchored: 0.8–1.8 rad); HD ≤ 0.06 rad.
/// - `tests/irat_trajectory.rs`: the real iRat path of the first 218 s (a 2.7 × 2.1 m road network)
///   with the bag's drift (distance −8 %, 0.6°/s yaw bias), ideal views per 10 cm and 45°: 615
///   experiences, 188 loop closures, none false; grid 1.6/1.0 → 0.79/0.20 rad, HD 0.24 → 0.07 rad.
///   2 % false recalls there cost most of the gain (grid 0.7/0.5 rad, one false closure).
/// - outside the tests (needs `cogmap-sim`, `cogmap-view`, `cogmap-expmap`): 300 s in the simulated
///   iRat maze with the sim's iRat odometry noise, OpenRatSLAM view cells on the rendered frames and
///   the real experience map: 890 views, 1203 experiences, 221 loop closures (none false), map
///   coherence grid 0.96/1.27 → 0.12/0.13 rad, HD 0.10 → 0.014 rad (the small model's values as first written:
///   0.19/0.24 rad).
///
/// Sweeps: `cargo test -p cogmap-attractor --test scripted_loop -- --ignored --nocapture` and
/// `... --test irat_trajectory -- --ignored --nocapture`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields, default)]
pub struct Params {
    /// Total neural activity energy `E` of global inhibition (Eq. (2) of Zeng et al.): after every step
    /// `w_inte + w_cali = E`. It sets the integrator's weight against which an injection competes; only
    /// the ratio `inject_weight/energy` matters. Unit: 1/rad² (default: `100.0`).
    pub energy: f64,
    /// Mutual inhibition of the integrator by the calibration cell, `Δ_inte` (Eq. (3)): per odometry step
    /// `w_inte ← w_inte − Δ_inte·w_cali`. Small, so that a strong cue barely weakens the integrator
    /// (default: `0.002`).
    pub delta_inte: f64,
    /// Mutual inhibition of the calibration cell by the integrator, `Δ_cali` (Eq. (3)): per odometry step
    /// `w_cali ← w_cali − Δ_cali·w_inte`. It sets how fast a cue fades once the view stops injecting:
    /// with `E = 100` a rejected cue of weight 100 decays to the floor in about 10 steps (~0.5 s of iRat
    /// odometry) (default: `0.2`).
    pub delta_cali: f64,
    /// Smallest weight either cell keeps after mutual inhibition, so that no weight reaches zero and every
    /// weighted mean stays defined. Unit: 1/rad² (default: `0.001`).
    pub weight_floor: f64,
    /// Injected weight `1/σ²_inject` of a familiar view before OpenRatSLAM's decay law (Eq. (5); the analogue
    /// of `pc_vt_inject_energy`): `w = inject_weight·(30 − e^{1.2·decay})/30`. Equal to `energy`, a fresh
    /// recall pulls the estimate about halfway (`w/(E + w)` ≈ 0.47) and is accepted for conflicts up to
    /// `threshold·(1 + w/E)` ≈ 0.94 rad. The small model started from 400: as coherent without false recalls,
    /// but with 2 % of views recalled at a wrong place one recall then pulls the network close enough
    /// to the wrong experience for a false loop closure (18 per run on the loop, 56–62 on the iRat path,
    /// against none with 100). Unit: 1/rad² (default: `100.0`).
    pub inject_weight: f64,
    /// Familiarity threshold of the phase estimate (Eq. (6)): if `|μ_cc − μ_cali| < threshold` the robot is
    /// in a familiar place and `μ_inte ← μ_cc`. Larger conflicts are ignored as cue conflicts; since
    /// `|μ_cc − μ_cali| = gap·w_inte/(w_inte + w_cali)`, a fresh recall is accepted for a gap up to
    /// `threshold·(1 + inject_weight/energy)` (≈ 0.94 rad with the defaults; on the torus the gap is
    /// the torus distance). 0.3 does better with ideal views on the iRat path (0.24 rad on x) but
    /// 4× worse in the simulated maze with real view cells (0.55 rad); 0.7 is as good as 0.5 there.
    /// Unit: rad (default: `0.5`).
    pub familiarity_threshold_rad: f64,
    /// One familiarity decision for the place: the integrators take `μ_cc` only when the HD ring and
    /// the grid torus both pass the threshold, so that a view whose heading contradicts the ring cannot
    /// drag the torus to an aliased grid phase (a 0.5 m grid repeats every 0.5 m) and vice versa.
    /// `false` decides per network, as the paper writes Eq. (6) (default: `true`).
    pub familiarity_joint: bool,
    /// In a familiar place the integrator absorbs the calibration cell's evidence along with its
    /// phase (see [`crate::Network::accept`]). Without it, Eqs. (2)–(3) have an absorbing state: once
    /// `w_cali/w_inte` exceeds `√(Δ_cali/Δ_inte)` (10 with the defaults; two fresh recalls 0.1 s apart
    /// do it) the integrator is pinned at the floor for good, every later view is "familiar" and the
    /// familiarity threshold never rejects a conflicting cue. `false` is the paper's Eq. (6) as written
    /// (default: `true`).
    pub familiar_absorbs_calibration: bool,
    /// Grid spacing `λ`: the distance that moves a grid phase once around its ring, so the velocity gain is
    /// `v_scale = 2π/λ`. The paper shows 0.5, 1.0 and 1.5 m. Unit: m (default: `0.5`).
    pub grid_spacing_m: f64,
    /// Rotation `θ_rot` from the experience-map frame to the grid's neural frame (the `θ` of the paper's
    /// grid correction). Path integration and phase correction use the same value. Unit: rad
    /// (default: `0.0`).
    pub theta_rot_rad: f64,
    /// The lattice of every grid module's torus: `square` (the paper's untwisted torus, square firing
    /// fields) or `hexagonal` (the twisted torus: velocity integrated in a 60° basis, hexagonal fields;
    /// every phase comparison uses the lattice's minimum-image distance, see [`crate::Lattice`])
    /// (default: `square`).
    pub grid_lattice: Lattice,
    /// Further grid modules run alongside the first (`grid_spacing_m`, `theta_rot_rad`), each its own
    /// torus with its own integrator and calibration cells, fed by the same HD ring and odometry, injected
    /// by the same views and corrected from the same map (Eq. (11) with its own `v_scale`, `θ_rot`).
    /// The experience decisions use the first module. Each entry: `{spacing_m, theta_rot_rad}` (m, rad)
    /// (default: `[]`, one module as in the paper).
    pub grid_modules: Vec<ModuleSpec>,
    /// HD phase at start, `μ_inte = μ_cali`. Unit: rad (default: `0.0`).
    pub initial_hd_phase_rad: f64,
    /// Grid phases `(φx, φy)` at start: the grid cell at `(0, 0)` fires at the map origin, as in the
    /// paper's Fig. 5. Unit: rad (default: `[0.0, 0.0]`).
    pub initial_grid_phase_rad: [f64; 2],
    /// Experience threshold on the phase distance `δ` (OpenRatSLAM `exp_delta_pc_threshold`), in cells:
    /// a new experience when `δ` to the current one exceeds it, a loop closure when an experience of the
    /// view is within it (default: `2.0`).
    pub exp_delta_pc_threshold: f64,
    /// Size of one grid "cell" in the distance `δ` (OpenRatSLAM `pc_cell_x_size`): a grid-phase distance
    /// `d` counts `d/(v_scale·pc_cell_x_size)` cells. Unit: m (default: `0.015`).
    pub pc_cell_x_size: f64,
    /// Size of one HD "cell" in the distance `δ` (OpenRatSLAM's 36 θ cells). Unit: degrees
    /// (default: `10.0`).
    pub hd_cell_size_deg: f64,
    /// Decay added to a view each time it is seen again while current (OpenRatSLAM `vt_active_decay`),
    /// and the floor of every view's decay; a view stops injecting once `decay ≥ ln 30/1.2 ≈ 2.83`
    /// (default: `1.0`).
    pub vt_active_decay: f64,
    /// Decay removed from every view on every view template message (OpenRatSLAM `pc_vt_restore`)
    /// (default: `0.05`).
    pub pc_vt_restore: f64,
    /// Number of newest view templates that never inject (OpenRatSLAM's hard-coded 10): a view injects
    /// only if `id < n_templates − vt_inject_min_age` (default: `10`).
    pub vt_inject_min_age: u32,
    /// `false` gives the paper's "no closed loop" runs: no energy injection and no CREATE_EDGE, only path
    /// integration and CREATE_NODE (default: `true`).
    pub closed_loop: bool,
    /// On a loop closure (CREATE_EDGE) set the network to the matched experience's corrected phases,
    /// as the experience map sets the robot onto that experience. The stored phases are only coherent
    /// if `φ'_n − v_scale·R(θ_rot)·p_org,n` is the same for every experience, i.e. if the network and
    /// the map move together; a recall pulls the network only part of the way, so without this the
    /// two drift apart by the remainder at every closure (default: `true`).
    pub recalibrate_on_closure: bool,
    /// Shift the network's current state with the current experience when a [`MapCorrection`] moves it,
    /// so that the network stays coherent with the robot's pose in the corrected map (see
    /// [`crate::Attractor::apply_correction`]) (default: `true`).
    ///
    /// [`MapCorrection`]: cogmap_core::MapCorrection
    pub recalibrate_on_correction: bool,
}

impl Default for Params {
    fn default() -> Self {
        Params {
            energy: 100.0,
            delta_inte: 0.002,
            delta_cali: 0.2,
            weight_floor: 1e-3,
            inject_weight: 100.0,
            familiarity_threshold_rad: 0.5,
            familiarity_joint: true,
            familiar_absorbs_calibration: true,
            grid_spacing_m: 0.5,
            theta_rot_rad: 0.0,
            grid_lattice: Lattice::Square,
            grid_modules: Vec::new(),
            initial_hd_phase_rad: 0.0,
            initial_grid_phase_rad: [0.0, 0.0],
            exp_delta_pc_threshold: 2.0,
            pc_cell_x_size: 0.015,
            hd_cell_size_deg: 10.0,
            vt_active_decay: 1.0,
            pc_vt_restore: 0.05,
            vt_inject_min_age: 10,
            closed_loop: true,
            recalibrate_on_closure: true,
            recalibrate_on_correction: true,
        }
    }
}

/// A parameter value the attractor cannot run with.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum ParamsError {
    /// The value is NaN, infinite, or outside its range.
    #[error("attractor parameter `{key}` = {value} is invalid: must be {expected}")]
    OutOfRange {
        /// The field name, as in the YAML.
        key: &'static str,
        /// The rejected value.
        value: f64,
        /// What the value must be.
        expected: &'static str,
    },
}

impl Params {
    /// The velocity gain `v_scale = 2π/λ` (rad of grid phase per metre).
    pub fn v_scale(&self) -> f64 {
        TAU / self.grid_spacing_m
    }

    /// The offset `θ_0 = exp_initial_em_deg − initial_hd_phase` (rad) between HD phase and map heading,
    /// with `exp_initial_em_deg` from the odometry section.
    pub fn theta_0(&self, odometry: &cogmap_core::OdometryParams) -> f64 {
        odometry.exp_initial_em_deg.to_radians() - self.initial_hd_phase_rad
    }

    /// Every grid module: the first from `grid_spacing_m`/`theta_rot_rad`, then [`Params::grid_modules`].
    pub fn module_specs(&self) -> Vec<ModuleSpec> {
        let first = ModuleSpec { spacing_m: self.grid_spacing_m, theta_rot_rad: self.theta_rot_rad };
        std::iter::once(first).chain(self.grid_modules.iter().copied()).collect()
    }

    /// Checks every value.
    ///
    /// # Errors
    /// [`ParamsError::OutOfRange`] naming the first invalid field.
    pub fn validate(&self) -> Result<(), ParamsError> {
        let positive = "finite and > 0";
        let non_negative = "finite and >= 0";
        let finite = "finite";
        let checks: [(&'static str, f64, &'static str, bool); 17] = [
            ("energy", self.energy, positive, self.energy > 0.0),
            ("delta_inte", self.delta_inte, "in [0, 1)", (0.0..1.0).contains(&self.delta_inte)),
            ("delta_cali", self.delta_cali, "in [0, 1)", (0.0..1.0).contains(&self.delta_cali)),
            ("weight_floor", self.weight_floor, positive, self.weight_floor > 0.0),
            ("inject_weight", self.inject_weight, non_negative, self.inject_weight >= 0.0),
            (
                "familiarity_threshold_rad",
                self.familiarity_threshold_rad,
                positive,
                self.familiarity_threshold_rad > 0.0,
            ),
            ("grid_spacing_m", self.grid_spacing_m, positive, self.grid_spacing_m > 0.0),
            ("theta_rot_rad", self.theta_rot_rad, finite, true),
            ("initial_hd_phase_rad", self.initial_hd_phase_rad, finite, true),
            ("initial_grid_phase_rad[0]", self.initial_grid_phase_rad[0], finite, true),
            ("initial_grid_phase_rad[1]", self.initial_grid_phase_rad[1], finite, true),
            ("exp_delta_pc_threshold", self.exp_delta_pc_threshold, positive, self.exp_delta_pc_threshold > 0.0),
            ("pc_cell_x_size", self.pc_cell_x_size, positive, self.pc_cell_x_size > 0.0),
            ("hd_cell_size_deg", self.hd_cell_size_deg, positive, self.hd_cell_size_deg > 0.0),
            ("vt_active_decay", self.vt_active_decay, non_negative, self.vt_active_decay >= 0.0),
            ("pc_vt_restore", self.pc_vt_restore, non_negative, self.pc_vt_restore >= 0.0),
            ("v_scale (from grid_spacing_m)", self.v_scale(), positive, self.v_scale() > 0.0),
        ];
        for (key, value, expected, ok) in checks {
            if !ok || !value.is_finite() {
                return Err(ParamsError::OutOfRange { key, value, expected });
            }
        }
        for m in &self.grid_modules {
            if !(m.spacing_m > 0.0 && m.spacing_m.is_finite() && (TAU / m.spacing_m).is_finite()) {
                return Err(ParamsError::OutOfRange {
                    key: "grid_modules[].spacing_m",
                    value: m.spacing_m,
                    expected: positive,
                });
            }
            if !m.theta_rot_rad.is_finite() {
                return Err(ParamsError::OutOfRange {
                    key: "grid_modules[].theta_rot_rad",
                    value: m.theta_rot_rad,
                    expected: finite,
                });
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_are_valid_and_derived_values_match() {
        let p = Params::default();
        assert_eq!(p.validate(), Ok(()));
        assert!((p.v_scale() - 4.0 * std::f64::consts::PI).abs() < 1e-12);
        assert!((p.theta_0(&cogmap_core::OdometryParams::default()) - 140f64.to_radians()).abs() < 1e-12);
    }

    #[test]
    fn invalid_values_name_the_key() {
        let p = Params { grid_spacing_m: 0.0, ..Params::default() };
        let e = p.validate().unwrap_err();
        assert!(e.to_string().contains("grid_spacing_m"), "{e}");
        let p = Params { energy: f64::NAN, ..Params::default() };
        assert!(matches!(p.validate(), Err(ParamsError::OutOfRange { key: "energy", .. })));
        let p = Params { grid_modules: vec![ModuleSpec { spacing_m: -0.7, theta_rot_rad: 0.0 }], ..Params::default() };
        assert!(matches!(p.validate(), Err(ParamsError::OutOfRange { key: "grid_modules[].spacing_m", .. })));
    }

    #[test]
    fn serde_defaults_and_unknown_keys() {
        let p: Params = serde_json::from_str(r#"{"grid_spacing_m": 1.0}"#).unwrap();
        assert_eq!(p.grid_spacing_m, 1.0);
        assert_eq!(p.energy, 100.0);
        assert!(serde_json::from_str::<Params>(r#"{"energy_typo": 1.0}"#).is_err());
        let p: Params =
            serde_json::from_str(r#"{"grid_lattice": "hexagonal", "grid_modules": [{"spacing_m": 0.7}]}"#).unwrap();
        assert_eq!(p.grid_lattice, Lattice::Hexagonal);
        assert_eq!(p.module_specs().iter().map(|m| m.spacing_m).collect::<Vec<_>>(), [0.5, 0.7]);
        let json = serde_json::to_string(&Params::default()).unwrap();
        assert_eq!(serde_json::from_str::<Params>(&json).unwrap(), Params::default());
    }
}
