//! [`Params`]: every setting of the experience map, `Default` = the iRat values.
use crate::error::MapError;
use serde::{Deserialize, Serialize};

/// Which back end corrects the map.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum Backend {
    /// Huber-robust non-linear least squares (Eq. (8), residual Eq. (9) of Zeng et al.) by sparse Levenberg–Marquardt,
    /// run after every loop closure (`CREATE_EDGE`).
    #[default]
    HuberLm,
    /// OpenRatSLAM's graph relaxation (`ExperienceMap::iterate`, `exp_loops` passes with `exp_correction`),
    /// run after every action as OpenRatSLAM does. The baseline.
    Relaxation,
}

impl std::str::FromStr for Backend {
    type Err = String;
    /// `huber_lm` (or `huber-lm`, `lm`) and `relaxation`.
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "huber_lm" | "huber-lm" | "lm" => Ok(Backend::HuberLm),
            "relaxation" => Ok(Backend::Relaxation),
            _ => Err(format!("unknown backend {s:?} (expected huber_lm or relaxation)")),
        }
    }
}

/// The robust loss `ρ` applied to each link's squared weighted residual `s = fᵀ Ω f`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum Loss {
    /// Plain least squares, `ρ(s) = s`.
    Trivial,
    /// Ceres' `HuberLoss(δ)`: `ρ(s) = s` for `s ≤ δ²`, `2δ√s − δ²` otherwise. `δ` is in the units of
    /// the weighted residual (metres when `weight_xy = 1`).
    Huber {
        /// `δ`, the residual norm where the loss turns from quadratic to linear.
        delta: f64,
    },
}

impl Loss {
    /// `(ρ(s), ρ'(s))`.
    pub fn eval(self, s: f64) -> (f64, f64) {
        match self {
            Loss::Trivial => (s, 1.0),
            Loss::Huber { delta } => {
                if s <= delta * delta {
                    (s, 1.0)
                } else {
                    let r = s.sqrt();
                    (2.0 * delta * r - delta * delta, delta / r)
                }
            }
        }
    }
}

/// Dynamic Covariance Scaling as a loss on top of `u = ρ(s)` (Agarwal et al. 2013): `(ψ(u), ψ'(u))` with
///
/// ```text
/// ψ(u) = u                      for u ≤ Φ
/// ψ(u) = 4Φu/(Φ + u) − Φ        for u > Φ,   ψ'(u) = (2Φ/(Φ + u))² = s²
/// ```
///
/// so that the IRLS weight `ψ'` is DCS's `s² = min(1, 2Φ/(Φ + u))²`; `ψ` is C¹ at `Φ` and bounded by `3Φ`.
/// `Φ ≤ 0` is the identity.
pub fn dcs(phi: f64, u: f64) -> (f64, f64) {
    if phi <= 0.0 || u <= phi {
        (u, 1.0)
    } else {
        let s = 2.0 * phi / (phi + u);
        (4.0 * phi * u / (phi + u) - phi, s * s)
    }
}

/// Settings of the sparse Levenberg–Marquardt solver ([`solve`](crate::solve)), usable without a map.
/// [`Params::solver`] builds one from the map's parameters.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SolverParams {
    /// Robust loss `ρ` of every link (the paper's Huber).
    pub loss: Loss,
    /// `Φ` of the Dynamic Covariance Scaling guard on loop-closure links (see [`Params::dcs_phi`]); `0` or
    /// negative turns the guard off.
    pub dcs_phi: f64,
    /// Most LM iterations (accepted or rejected steps).
    pub max_iterations: usize,
    /// Wall-clock safety net, seconds: the solve stops at the first iteration past it and reports
    /// [`Termination::TimeBudget`](crate::Termination::TimeBudget). Iteration limits and tolerances,
    /// not this, decide normal results.
    pub max_seconds: f64,
    /// Stop when `|Δcost| ≤ function_tolerance · cost` (Ceres' `function_tolerance`).
    pub function_tolerance: f64,
    /// A graph that is this solver's last converged solution plus edges adding at most
    /// `start_tolerance · cost` is not re-solved (0 iterations, [`Termination::FunctionTolerance`](crate::Termination::FunctionTolerance)):
    /// re-solving could lower the cost by no more than that plus what the converged solve left. The
    /// plain solver's is `function_tolerance`; the experience map's is [`Params::defer_tolerance`].
    pub start_tolerance: f64,
    /// Stop when `max |∇cost| ≤ gradient_tolerance` (Ceres' `gradient_tolerance`).
    pub gradient_tolerance: f64,
    /// Stop when `‖δ‖ ≤ parameter_tolerance · (‖x‖ + parameter_tolerance)` (Ceres' `parameter_tolerance`).
    pub parameter_tolerance: f64,
    /// Initial trust-region radius `μ` of the LM damping `(JᵀJ + diag(JᵀJ)/μ)` (Ceres: `1e4`).
    pub initial_trust_region_radius: f64,
    /// After an accepted step, try a chord step first: the last factorisation with the new gradient,
    /// kept when its gain ratio exceeds 0.25 (a poor one re-linearises). Cheap for the map's warm
    /// solves, which start near the optimum; off for a graph from dead reckoning, where the stale
    /// Jacobians cost convergence (M3500 stopped at cost 72.96 after 200 iterations with them).
    pub chord_steps: bool,
}

impl Default for SolverParams {
    fn default() -> Self {
        Params::default().solver()
    }
}

/// Every setting of the experience map. `Default` = the iRat values of OpenRatSLAM's
/// `config_irataus.txt` and the solver settings of Zeng et al. (Ceres' defaults).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields, default)]
pub struct Params {
    /// Which back end corrects the map (default: `huber_lm`).
    pub backend: Backend,
    /// Relaxation passes over every link per action, OpenRatSLAM's `exp_loops` (default: `20`).
    pub exp_loops: usize,
    /// Fraction of a link's error each relaxation step removes at either end, OpenRatSLAM's
    /// `exp_correction` (default: `0.5`).
    pub exp_correction: f64,
    /// Huber `δ` of Ceres' `HuberLoss` on each link's weighted residual norm `√(fᵀΩf)`, metres-equivalent;
    /// links whose weighted error exceeds it pull with a bounded force. `0` or negative means plain least
    /// squares (default: `0.05`).
    pub huber_delta: f64,
    /// `Φ` of the gross-outlier guard on loop-closure links: Dynamic Covariance Scaling (Agarwal et al.,
    /// ICRA 2013) on top of Huber. A loop closure whose Huber loss `u = ρ(fᵀΩf)` exceeds `Φ` is
    /// down-weighted by `s² = (2Φ/(Φ + u))²`: its loss becomes the redescending `ψ(u) = 4Φu/(Φ + u) − Φ`
    /// ([`dcs`](crate::dcs), bounded by `3Φ`; `ψ = u` up to `Φ`, so closures that agree with the map are
    /// optimised exactly as in the paper's Huber problem). Odometry links (the spanning tree of the links
    /// in creation order, [`PoseGraph::loop_closures`](crate::PoseGraph::loop_closures)) are never
    /// guarded. Unit: the loss's (m²-equivalent with `weight_xy = 1`). With `huber_delta = 0.05` and
    /// `Φ = 0.1` the guard starts at a weighted residual norm of `(Φ + δ²)/(2δ)` ≈ 1.0 m-equivalent,
    /// halves a closure's pull at ≈ 1.9 m (a 0.59 rad heading disagreement with `weight_theta = 10`) and
    /// cuts it to a tenth at ≈ 5.3 m. What it trades: a smaller `Φ` rejects more wrong closures but also
    /// doubts a correct one that ends a long drift — on the 16-minute synthetic iRat bag (all closures
    /// correct, the largest residual at the optimum 0.41 m-equivalent) `Φ = 0.02` or `0.01` leave loops
    /// open at their first closure and the ATE goes from 0.28 m to 0.56 m / 0.63 m, while `Φ = 0.1`
    /// leaves that run as it is. `0` or negative turns the guard off (default: `0.1`).
    pub dcs_phi: f64,
    /// Weight of the x and y residual terms, 1/m² (the information matrix diagonal) (default: `1.0`).
    pub weight_xy: f64,
    /// Weight of the wrapped θ residual term, 1/rad² (default: `10.0`: a link's heading is trusted more
    /// than its position, which keeps a single wrong loop closure from folding a loop; see the crate tests).
    pub weight_theta: f64,
    /// Weight of the x and y residual terms of a loop-closure link (`CREATE_EDGE`), 1/m² (default: `0.03`).
    ///
    /// A closure's position is only as good as place recognition: the robot is somewhere in the matched
    /// view's place field, not on the experience itself. Measured on the 16-minute synthetic iRat bag, the
    /// robot is 2.0 cm (σ, along its path) from the matched experience at a closure, against ~0.5 mm of
    /// odometry error over a typical 1.5 cm odometry link; closures also come early (−5 mm on average), so at
    /// full weight they pull the map together. Their heading keeps `weight_theta`: the view fixes it to a
    /// template column (~1°). On that bag the ATE is 0.190 m at `1.0` (every link alike), 0.162 m at `0.1`,
    /// 0.152 m at `0.03` and 0.148 m at `0.01` (Sim(2) ATE best at `0.03`: 0.058 m). The relaxation back
    /// end does not weigh links.
    pub closure_weight_xy: f64,
    /// With [`closure_keeps_odometry`](cogmap_core::OdometryParams::closure_keeps_odometry): estimate the
    /// odometry's yaw-rate bias from the optimised map after every optimisation and take it out of every link
    /// (`facing + b·Δt`; see the crate's `calibration` module). A constant yaw-rate error grows a loop's
    /// heading error with its length, which no single link information fits. OpenRatSLAM's closure model
    /// restarts the odometry at every closure and the attractor with it; there the map's turn away from
    /// the attractor's stored headings made coherence worse (0.167 → 0.919 rad on the default bag), so
    /// it is not used (cogmap; OpenRatSLAM has no such step) (default: `true`).
    pub calibrate_yaw_rate_bias: bool,
    /// With [`closure_keeps_odometry`](cogmap_core::OdometryParams::closure_keeps_odometry): derive the
    /// links' information from the optimised map's own residuals (variance-component estimation, the
    /// crate's `noise` module): the odometry links' along / across / heading and the loop closures'
    /// position / heading information are the constants' below divided by variance factors re-estimated
    /// as the loop closures grow. Off by default: on the five synthetic bags it made every map worse
    /// (ideal 0.018 → 0.029 m, default 0.088 → 0.155 m SE(2) ATE), because a traverse's closures err
    /// alike (the robot keeps to one side of the road for the whole traverse) while the estimate assumes
    /// independent errors, so it finds the closures 2–4× more exact than they are and the odometry less;
    /// see the README (default: `false`).
    pub estimate_link_noise: bool,
    /// Weight of the constants in that estimate, in pseudo-observations (`ν₀`): a group's variance is
    /// `(Σ w e² + ν₀·σ²_constant)/(r + ν₀)` with `r` its redundancy, so a group the data say little about
    /// stays near its constant (default: `10.0`).
    pub noise_prior_dof: f64,
    /// Mean position of the robot along its path relative to the matched experience at a loop closure,
    /// metres (negative: short of it), with [`closure_keeps_odometry`](cogmap_core::OdometryParams::closure_keeps_odometry).
    /// Measured by `cogmap evaluate` (closure offsets against ground truth, zero-offset model) on the five
    /// synthetic bags; see the README, "Loop closures that keep the robot where odometry puts it"
    /// (default: `-0.004`).
    pub closure_offset_along_m: f64,
    /// σ of that offset along the robot's path, metres (measured as above) (default: `0.017`).
    pub closure_sigma_along_m: f64,
    /// σ of the offset across the robot's path, metres (measured as above) (default: `0.017`).
    pub closure_sigma_across_m: f64,
    /// σ of the heading of the matched experience relative to the robot at a closure, radians (measured
    /// as above) (default: `0.05`).
    pub closure_sigma_theta_rad: f64,
    /// Lag-one correlation `ρ` of the along-track error of consecutive loop closures of one revisit (the
    /// crate's `revisit` module): a closure that continues a revisit keeps `(1 − ρ)/(1 + ρ)` of its
    /// along-track information, so the revisit's closures tell the map what an AR(1) sequence of errors
    /// knows about their common offset. `cogmap evaluate` measures it ("consecutive closures of one
    /// revisit"): 0.39–0.59 on the five synthetic bags (across 0.983–0.998, heading 0.54–0.67). Off by
    /// default (`0`: every closure independent, as before): with the measured values the maps were no
    /// better (16-minute bags within 1 mm of SE(2) ATE) and the ideal bag's worse (0.018 → 0.022 m, 0.019
    /// with the heading's left at 0); see the README (default: `0.0`).
    pub closure_correlation_along: f64,
    /// The same for the across-track error (measured 0.983–0.998: the robot keeps to one side of the old
    /// path for the whole traverse) (default: `0.0`).
    pub closure_correlation_across: f64,
    /// The same for the heading (measured 0.54–0.67) (default: `0.0`).
    pub closure_correlation_theta: f64,
    /// A per-revisit offset unknown (the crate's `revisit` module, [`Offset`](crate::Offset)): every loop
    /// closure of one revisit (a run of closures onto neighbouring old experiences,
    /// [`revisit::previous`](crate::revisit::previous)) is measured from `e_j ⊕ o_r`, the matched
    /// experience displaced by the revisit's offset `o_r` (along, across, heading in the matched
    /// experience's frame), a vertex of the map's graph with the prior
    /// `o_r ~ N(0, diag(σ_c,along², σ_c,across², σ_c,θ²))` (`closure_revisit_sigma_*`); each closure then
    /// keeps its own σ_i² = σ_closure² − σ_c² per axis, so one closure alone weighs as before and the `N`
    /// closures of a revisit have the covariance `σ_i²·I + σ_c²·11ᵀ`, modelled exactly instead of as
    /// independent. Replaces the AR(1) scaling (`closure_correlation_*` are then not used). With
    /// [`closure_keeps_odometry`](cogmap_core::OdometryParams::closure_keeps_odometry) and the `huber_lm`
    /// back end only, and not together with [`estimate_link_noise`](Self::estimate_link_noise) or the
    /// arrival test ([`closure_check_chi2`](Self::closure_check_chi2)), whose statistics know no offset
    /// vertex (then it is not used). Off by default: see the README, issue #13 (default: `false`).
    pub closure_revisit_offset: bool,
    /// σ_c of a revisit's common along-track offset, metres: the part of
    /// [`closure_sigma_along_m`](Self::closure_sigma_along_m) that the closures of one revisit share.
    /// Measured with `cogmap evaluate --truth` ("revisits' variance components", a one-way random-effects
    /// analysis of variance of the closure errors grouped by revisit) at the default parameters on the
    /// five synthetic bags: 0.0071–0.0114, median 0.0083 (each closure's own σ_i 0.012–0.017); `0` holds
    /// the axis at zero (default: `0.008`).
    pub closure_revisit_sigma_along_m: f64,
    /// σ_c of a revisit's common across-track offset, metres (measured as above: 0.0127–0.0189, median
    /// 0.0145; σ_i 0.003–0.005: the robot keeps to one side of the old path) (default: `0.014`).
    pub closure_revisit_sigma_across_m: f64,
    /// σ_c of a revisit's common heading offset, radians (measured as above: 0.016–0.028, median 0.026;
    /// σ_i 0.036–0.039) (default: `0.026`).
    pub closure_revisit_sigma_theta_rad: f64,
    /// σ of an odometry link's position error, metres: the scale that `weight_xy` stands for, so that a
    /// closure's position weight is `weight_xy·(link_sigma_xy_m/σ)²`. Measured with `cogmap evaluate
    /// --truth <bag>.gt.csv` (odometry links against the simulator's exact ground truth; the recorded
    /// overhead pose adds its own 2 mm of noise) on the default `irat` bag: 2.9 mm along the path, 1.0 mm
    /// across (default: `0.002`).
    pub link_sigma_xy_m: f64,
    /// σ of an odometry link's heading error, radians: the scale that `weight_theta` stands for (measured
    /// as above, 8 mrad; with [`calibrate_yaw_rate_bias`](Self::calibrate_yaw_rate_bias) the part of it
    /// that grows with a loop's length is taken out) (default: `0.008`).
    pub link_sigma_theta_rad: f64,
    /// The arrival test of a loop closure (with
    /// [`closure_keeps_odometry`](cogmap_core::OdometryParams::closure_keeps_odometry) and the
    /// `huber_lm` back end; the crate's `arrival` module): a new closure whose χ² against the current
    /// map, in the whitened units of the measured σ above (3 degrees of freedom), exceeds this is
    /// rejected — kept in the map, marked [`Link::rejected`](crate::Link::rejected), with no weight in
    /// the optimisation — and comes back when a later estimate agrees with it or when two later rejected
    /// closures agree with it and each other. `0` turns the test off. Off by default: on the five
    /// synthetic bags it rejected only correct closures (all within 0.10 m of the truth), the first ones
    /// after a long exploration, where the map's estimate is off by more than the measured σ allow
    /// (decimetres to metres, from the yaw-rate bias and distance scale), and on the `hard` bag the
    /// delayed corrections broke the run (ATE 0.165 → 1.228 m); see the README, "The back end on the
    /// field's pose graphs" (default: `0`; [`CHI2_3_999`](crate::consistency::CHI2_3_999) = 16.266 is the
    /// value measured).
    pub closure_check_chi2: f64,
    /// σ of the odometry's yaw-rate bias that the arrival test allows beyond what
    /// [`calibrate_yaw_rate_bias`](Self::calibrate_yaw_rate_bias) has taken out, rad/s: a heading error
    /// `δb·Δt` shared by every link of a path (the crate's `arrival` module). Before the first loop closures
    /// the calibration knows nothing, and the iRat-like odometry's bias is 0.01 rad/s (0.6°/s; the `irat`
    /// preset of `cogmap simulate`, 0.02 for `hard`): without it, every first closure after more than a
    /// minute of exploration was rejected (49 of 1 372 on seed 2, all right within 0.10 m), its heading
    /// residual ~1 rad where independent 8 mrad link errors allow 0.17; with it 3 (default: `0.01`).
    pub closure_check_yaw_rate_sigma_rad_s: f64,
    /// Most LM iterations per optimisation (default: `50`).
    pub max_iterations: usize,
    /// Wall-clock safety net of one optimisation, seconds: results are decided by `max_iterations` and
    /// the tolerances, and a solve that hits this limit reports [`Termination::TimeBudget`](crate::Termination::TimeBudget)
    /// (it must never trigger in normal runs; the largest iRat solve takes milliseconds) (default: `30.0`).
    pub max_solve_seconds: f64,
    /// Relative cost change that ends the optimisation, Ceres' `function_tolerance` (default: `1e-6`).
    pub function_tolerance: f64,
    /// A loop closure whose links add at most `defer_tolerance · cost` to the cost of the last
    /// optimised map (their weighted squared residual at the current poses, a fraction of the whole
    /// objective) is not optimised for at once: re-solving could lower the cost by no more than that
    /// (plus what the last solve left), so the map stays as it is and the closure counts at the next
    /// optimisation, where it adds to the next closure's cost. The deferred cost never exceeds this
    /// fraction of the objective: a number decides, never time. `function_tolerance` or below: every
    /// closure is solved for (default: `3e-3`).
    pub defer_tolerance: f64,
    /// Gradient max-norm that ends the optimisation, Ceres' `gradient_tolerance` (default: `1e-10`).
    pub gradient_tolerance: f64,
    /// Relative step size that ends the optimisation, Ceres' `parameter_tolerance` (default: `1e-8`).
    pub parameter_tolerance: f64,
    /// Initial LM trust-region radius, Ceres' `initial_trust_region_radius` (default: `1e4`).
    pub initial_trust_region_radius: f64,
}

impl Default for Params {
    fn default() -> Self {
        Params {
            backend: Backend::HuberLm,
            exp_loops: 20,
            exp_correction: 0.5,
            huber_delta: 0.05,
            dcs_phi: 0.1,
            weight_xy: 1.0,
            weight_theta: 10.0,
            closure_weight_xy: 0.03,
            calibrate_yaw_rate_bias: true,
            estimate_link_noise: false,
            noise_prior_dof: 10.0,
            closure_offset_along_m: -0.004,
            closure_sigma_along_m: 0.017,
            closure_sigma_across_m: 0.017,
            closure_sigma_theta_rad: 0.05,
            closure_correlation_along: 0.0,
            closure_correlation_across: 0.0,
            closure_correlation_theta: 0.0,
            closure_revisit_offset: false,
            closure_revisit_sigma_along_m: 0.008,
            closure_revisit_sigma_across_m: 0.014,
            closure_revisit_sigma_theta_rad: 0.026,
            link_sigma_xy_m: 0.002,
            link_sigma_theta_rad: 0.008,
            closure_check_chi2: 0.0,
            closure_check_yaw_rate_sigma_rad_s: 0.01,
            max_iterations: 50,
            max_solve_seconds: 30.0,
            function_tolerance: 1e-6,
            defer_tolerance: 3e-3,
            gradient_tolerance: 1e-10,
            parameter_tolerance: 1e-8,
            initial_trust_region_radius: 1e4,
        }
    }
}

impl Params {
    /// Checks every value against its range.
    ///
    /// # Errors
    /// [`MapError::InvalidParam`] naming the first key out of range and its bound.
    pub fn validate(&self) -> Result<(), MapError> {
        let check = |key: &'static str, value: f64, ok: bool, bound: &'static str| {
            if ok && value.is_finite() {
                Ok(())
            } else {
                Err(MapError::InvalidParam { key, value, bound })
            }
        };
        let positive = "finite and > 0";
        let non_negative = "finite and ≥ 0 (0 = off)";
        check(
            "exp_correction",
            self.exp_correction,
            self.exp_correction > 0.0 && self.exp_correction <= 0.5,
            "in (0, 0.5]",
        )?;
        check("huber_delta", self.huber_delta, self.huber_delta >= 0.0, non_negative)?;
        check("dcs_phi", self.dcs_phi, self.dcs_phi >= 0.0, non_negative)?;
        check("weight_xy", self.weight_xy, self.weight_xy > 0.0, positive)?;
        check("weight_theta", self.weight_theta, self.weight_theta > 0.0, positive)?;
        check("noise_prior_dof", self.noise_prior_dof, self.noise_prior_dof > 0.0, positive)?;
        check("closure_weight_xy", self.closure_weight_xy, self.closure_weight_xy > 0.0, positive)?;
        check("closure_check_chi2", self.closure_check_chi2, self.closure_check_chi2 >= 0.0, non_negative)?;
        check(
            "closure_check_yaw_rate_sigma_rad_s",
            self.closure_check_yaw_rate_sigma_rad_s,
            self.closure_check_yaw_rate_sigma_rad_s >= 0.0,
            non_negative,
        )?;
        check("max_iterations", self.max_iterations as f64, self.max_iterations >= 1, "≥ 1")?;
        check("max_solve_seconds", self.max_solve_seconds, self.max_solve_seconds > 0.0, positive)?;
        check("function_tolerance", self.function_tolerance, self.function_tolerance >= 0.0, non_negative)?;
        check("defer_tolerance", self.defer_tolerance, (0.0..=0.1).contains(&self.defer_tolerance), "in [0, 0.1]")?;
        check("gradient_tolerance", self.gradient_tolerance, self.gradient_tolerance >= 0.0, non_negative)?;
        check("parameter_tolerance", self.parameter_tolerance, self.parameter_tolerance >= 0.0, non_negative)?;
        check(
            "initial_trust_region_radius",
            self.initial_trust_region_radius,
            self.initial_trust_region_radius > 0.0,
            positive,
        )?;
        for (key, value) in [
            ("closure_sigma_along_m", self.closure_sigma_along_m),
            ("closure_sigma_across_m", self.closure_sigma_across_m),
            ("closure_sigma_theta_rad", self.closure_sigma_theta_rad),
            ("link_sigma_xy_m", self.link_sigma_xy_m),
            ("link_sigma_theta_rad", self.link_sigma_theta_rad),
        ] {
            check(key, value, value > 0.0, positive)?;
        }
        for (key, value) in [
            ("closure_correlation_along", self.closure_correlation_along),
            ("closure_correlation_across", self.closure_correlation_across),
            ("closure_correlation_theta", self.closure_correlation_theta),
        ] {
            check(key, value, (0.0..1.0).contains(&value), "in [0, 1)")?;
        }
        for (key, value, total) in [
            ("closure_revisit_sigma_along_m", self.closure_revisit_sigma_along_m, self.closure_sigma_along_m),
            ("closure_revisit_sigma_across_m", self.closure_revisit_sigma_across_m, self.closure_sigma_across_m),
            ("closure_revisit_sigma_theta_rad", self.closure_revisit_sigma_theta_rad, self.closure_sigma_theta_rad),
        ] {
            check(key, value, (0.0..total).contains(&value), "in [0, the closure's σ on that axis)")?;
        }
        check(
            "closure_offset_along_m",
            self.closure_offset_along_m,
            self.closure_offset_along_m.abs() < 1.0,
            "finite, |x| < 1 m",
        )?;
        Ok(())
    }

    /// OpenRatSLAM's experience map: its graph relaxation (with
    /// [`OdometryParams::openratslam`](cogmap_core::OdometryParams::openratslam), its loop closures too),
    /// every loop closure taken.
    pub fn openratslam() -> Params {
        Params {
            backend: Backend::Relaxation,
            calibrate_yaw_rate_bias: false,
            estimate_link_noise: false,
            closure_check_chi2: 0.0,
            ..Params::default()
        }
    }

    /// The per-axis factors `(s_xy, s_θ)` that turn the map's information matrices into whitened units
    /// of the measured σ: an odometry link's `Ω = diag(w_xy, w_xy, w_θ)` stands for
    /// `diag(1/σ_link,xy², 1/σ_link,xy², 1/σ_link,θ²)`, so `s_xy = 1/(w_xy·σ_link,xy²)` and
    /// `s_θ = 1/(w_θ·σ_link,θ²)`, and a link's measured information is `D Ω D` with
    /// `D = diag(√s_xy, √s_xy, √s_θ)` (a loop closure's [`closure_information`](Self::closure_information)
    /// becomes `diag(1/σ_along², 1/σ_across², 1/σ_θ²)`).
    pub fn whitening(&self) -> (f64, f64) {
        (
            1.0 / (self.weight_xy * self.link_sigma_xy_m.powi(2)),
            1.0 / (self.weight_theta * self.link_sigma_theta_rad.powi(2)),
        )
    }

    /// The information of a loop closure with [`closure_keeps_odometry`](cogmap_core::OdometryParams::closure_keeps_odometry),
    /// in the robot's frame (along its path, across it, heading): each axis weighs
    /// `weight·(σ_link/σ_closure)²`, an odometry link's weight scaled by how much less exact place
    /// recognition is than odometry,
    /// ```text
    /// Ω = diag(w_xy·(σ_link,xy/σ_along)², w_xy·(σ_link,xy/σ_across)², w_θ·(σ_link,θ/σ_θ)²)
    /// ```
    pub fn closure_information(&self) -> [[f64; 3]; 3] {
        let ratio = |a: f64, b: f64| (a / b).powi(2);
        let along = self.weight_xy * ratio(self.link_sigma_xy_m, self.closure_sigma_along_m);
        let across = self.weight_xy * ratio(self.link_sigma_xy_m, self.closure_sigma_across_m);
        let theta = self.weight_theta * ratio(self.link_sigma_theta_rad, self.closure_sigma_theta_rad);
        [[along, 0.0, 0.0], [0.0, across, 0.0], [0.0, 0.0, theta]]
    }

    /// [`closure_information`](Self::closure_information) of a loop closure that continues a revisit
    /// (the crate's `revisit` module): each axis scaled by `(1 − ρ)/(1 + ρ)` with its lag-one correlation
    /// `closure_correlation_*`, the effective-sample-size share of an AR(1) sequence of errors,
    /// ```text
    /// Ω_revisit = diag(Ω_along·(1−ρ_along)/(1+ρ_along), Ω_across·(1−ρ_across)/(1+ρ_across), Ω_θ·(1−ρ_θ)/(1+ρ_θ))
    /// ```
    pub fn closure_information_in_revisit(&self) -> [[f64; 3]; 3] {
        let mut o = self.closure_information();
        let rho = [self.closure_correlation_along, self.closure_correlation_across, self.closure_correlation_theta];
        for (k, r) in rho.into_iter().enumerate() {
            o[k][k] *= crate::revisit::information_fraction(r);
        }
        o
    }

    /// [`closure_information`](Self::closure_information) of a closure measured through its revisit's
    /// offset ([`closure_revisit_offset`](Self::closure_revisit_offset)): the closure's own share of the
    /// variance, `σ_i² = σ_closure² − σ_c²` per axis,
    /// ```text
    /// Ω_i = diag(w_xy·σ_link,xy²/(σ_along² − σ_c,along²), w_xy·σ_link,xy²/(σ_across² − σ_c,across²), w_θ·σ_link,θ²/(σ_θ² − σ_c,θ²))
    /// ```
    pub fn closure_information_with_revisit_offset(&self) -> [[f64; 3]; 3] {
        let own = |link: f64, total: f64, common: f64| link * link / (total * total - common * common);
        let along =
            self.weight_xy * own(self.link_sigma_xy_m, self.closure_sigma_along_m, self.closure_revisit_sigma_along_m);
        let across = self.weight_xy
            * own(self.link_sigma_xy_m, self.closure_sigma_across_m, self.closure_revisit_sigma_across_m);
        let theta = self.weight_theta
            * own(self.link_sigma_theta_rad, self.closure_sigma_theta_rad, self.closure_revisit_sigma_theta_rad);
        [[along, 0.0, 0.0], [0.0, across, 0.0], [0.0, 0.0, theta]]
    }

    /// The diagonal information of a revisit offset's prior, in the map's weights,
    /// `(w_xy·(σ_link,xy/σ_c,along)², w_xy·(σ_link,xy/σ_c,across)², w_θ·(σ_link,θ/σ_c,θ)²)`; an axis with
    /// `σ_c = 0` gets [`HELD`](Self::HELD) (the offset stays at zero on it).
    pub fn revisit_offset_prior(&self) -> [f64; 3] {
        let prior =
            |w: f64, link: f64, common: f64| if common > 0.0 { w * (link / common).powi(2) } else { Self::HELD };
        [
            prior(self.weight_xy, self.link_sigma_xy_m, self.closure_revisit_sigma_along_m),
            prior(self.weight_xy, self.link_sigma_xy_m, self.closure_revisit_sigma_across_m),
            prior(self.weight_theta, self.link_sigma_theta_rad, self.closure_revisit_sigma_theta_rad),
        ]
    }

    /// The prior information that holds an offset axis with `σ_c = 0` at zero (`1e12`: a step of
    /// `1e-12` of the gradient).
    pub const HELD: f64 = 1e12;

    /// The solver settings these parameters imply.
    pub fn solver(&self) -> SolverParams {
        SolverParams {
            loss: if self.huber_delta > 0.0 { Loss::Huber { delta: self.huber_delta } } else { Loss::Trivial },
            dcs_phi: self.dcs_phi,
            max_iterations: self.max_iterations,
            max_seconds: self.max_solve_seconds,
            function_tolerance: self.function_tolerance,
            start_tolerance: self.function_tolerance,
            gradient_tolerance: self.gradient_tolerance,
            parameter_tolerance: self.parameter_tolerance,
            initial_trust_region_radius: self.initial_trust_region_radius,
            chord_steps: true,
        }
    }

    /// The solver settings of the experience map's optimisation after a loop closure: [`solver`](Self::solver)
    /// with [`defer_tolerance`](Self::defer_tolerance) as the start tolerance (at least the function
    /// tolerance).
    pub fn map_solver(&self) -> SolverParams {
        SolverParams { start_tolerance: self.defer_tolerance.max(self.function_tolerance), ..self.solver() }
    }

    /// The information matrix `Ω = diag(weight_xy, weight_xy, weight_theta)` of an odometry link.
    pub fn information(&self) -> [[f64; 3]; 3] {
        [[self.weight_xy, 0.0, 0.0], [0.0, self.weight_xy, 0.0], [0.0, 0.0, self.weight_theta]]
    }

    /// The information matrix of a link: [`Params::information`] for an odometry link, and for a
    /// loop-closure link `Ω = diag(closure_weight_xy, closure_weight_xy, weight_theta)`.
    pub fn link_information(&self, loop_closure: bool) -> [[f64; 3]; 3] {
        let xy = if loop_closure { self.closure_weight_xy } else { self.weight_xy };
        [[xy, 0.0, 0.0], [0.0, xy, 0.0], [0.0, 0.0, self.weight_theta]]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn unknown_key_is_rejected_and_missing_keys_default() {
        let p: Params = serde_json::from_str(r#"{"exp_loops": 10}"#).unwrap();
        assert_eq!(p.exp_loops, 10);
        assert_eq!(p.exp_correction, 0.5);
        let e = serde_json::from_str::<Params>(r#"{"exp_loop": 10}"#).unwrap_err().to_string();
        assert!(e.contains("exp_loop"), "{e}");
    }

    #[test]
    fn validate_names_the_key_and_its_bound() {
        assert!(Params::default().validate().is_ok());
        let e = Params { closure_weight_xy: -1.0, ..Params::default() }.validate().unwrap_err().to_string();
        assert!(e.contains("closure_weight_xy") && e.contains("> 0"), "{e}");
        let e = Params { dcs_phi: f64::NAN, ..Params::default() }.validate().unwrap_err().to_string();
        assert!(e.contains("dcs_phi"), "{e}");
        let e = Params { max_iterations: 0, ..Params::default() }.validate().unwrap_err().to_string();
        assert!(e.contains("max_iterations") && e.contains("≥ 1"), "{e}");
        let e = Params { huber_delta: -0.5, ..Params::default() }.validate().unwrap_err().to_string();
        assert!(e.contains("huber_delta") && e.contains("-0.5") && e.contains("≥ 0"), "{e}");
        let e = Params { max_solve_seconds: -1.0, ..Params::default() }.validate().unwrap_err().to_string();
        assert!(e.contains("max_solve_seconds") && e.contains("> 0"), "{e}");
    }

    #[test]
    fn dcs_is_the_identity_up_to_phi_and_redescends_beyond() {
        assert_eq!(dcs(0.1, 0.05), (0.05, 1.0));
        assert_eq!(dcs(0.0, 5.0), (5.0, 1.0), "Φ = 0 is off");
        // u = 0.3: s = 2·0.1/0.4 = 0.5, weight s² = 0.25, ψ = 4·0.1·0.3/0.4 − 0.1 = 0.2
        let (psi, w) = dcs(0.1, 0.3);
        assert!((w - 0.25).abs() < 1e-12 && (psi - 0.2).abs() < 1e-12, "{psi} {w}");
        // ψ' is the weight, ψ is C¹ at Φ and bounded by 3Φ
        let h = 1e-6;
        assert!(((dcs(0.1, 0.3 + h).0 - dcs(0.1, 0.3 - h).0) / (2.0 * h) - w).abs() < 1e-6);
        assert!((dcs(0.1, 0.1 + h).0 - 0.1).abs() < 2e-6 && (dcs(0.1, 0.1 + h).1 - 1.0).abs() < 1e-4);
        assert!(dcs(0.1, 1e12).0 < 0.3 && dcs(0.1, 1e12).0 > 0.299);
    }

    #[test]
    fn huber_matches_ceres_convention() {
        let l = Loss::Huber { delta: 0.5 };
        assert_eq!(l.eval(0.16), (0.16, 1.0));
        assert_eq!(Params { huber_delta: 0.0, ..Params::default() }.solver().loss, Loss::Trivial);
        let (rho, d) = l.eval(4.0); // |r| = 2
        assert!((rho - (2.0 * 0.5 * 2.0 - 0.25)).abs() < 1e-12);
        assert!((d - 0.25).abs() < 1e-12);
    }
}
