use crate::Stamp;
use serde::{Deserialize, Serialize};

/// One odometry sample: the only fields OpenRatSLAM reads from `nav_msgs/Odometry`
/// (`header.stamp`, `twist.twist.linear.x`, `twist.twist.angular.z`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Odometry {
    /// Header stamp.
    pub stamp: Stamp,
    /// Forward speed `v`, m/s.
    pub v: f64,
    /// Yaw rate `ω`, rad/s (counter-clockwise positive).
    pub omega: f64,
}

impl Odometry {
    /// A sample at `stamp` with forward speed `v` (m/s) and yaw rate `omega` (rad/s).
    pub fn new(stamp: Stamp, v: f64, omega: f64) -> Self {
        Odometry { stamp, v, omega }
    }
}

/// Why an odometry sample was not integrated.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum OdometryRejection {
    /// The stamp is not later than the previous accepted stamp; the sample is ignored and the clock
    /// keeps the previous stamp.
    NotIncreasing {
        /// The previous stamp.
        previous: Stamp,
    },
    /// `v` or `ω` is NaN or infinite; the clock advances to this stamp, so the interval is lost
    /// (treated as no motion) rather than poisoning every phase with NaN.
    NonFinite,
    /// More than [`OdometryClock::max_gap_s`] since the previous sample; the clock advances to this
    /// stamp without integrating, since a constant twist over a long gap is not a motion estimate.
    Gap {
        /// The gap, seconds.
        seconds: f64,
    },
    /// `|v|` above [`OdometryClock::max_speed_mps`] or `|ω|` above [`OdometryClock::max_yaw_rate_rad_s`]:
    /// beyond what the robot can do, so a corrupt sample, not motion; the clock advances to this stamp and
    /// the interval is lost, as for [`OdometryRejection::NonFinite`].
    TooFast {
        /// The sample's forward speed, m/s.
        v: f64,
        /// The sample's yaw rate, rad/s.
        omega: f64,
    },
}

/// What one odometry sample means for an integrator.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum OdomStep {
    /// The first sample: it only stores the time (as OpenRatSLAM does).
    First,
    /// Integrate `v` and `ω` over `dt` seconds (`dt` = stamp difference, never an assumed rate).
    Move {
        /// Seconds since the previous accepted sample, `> 0`.
        dt: f64,
        /// Forward speed, m/s: the sample's, times [`OdometryClock::distance_scale`].
        v: f64,
        /// Yaw rate, rad/s.
        omega: f64,
    },
    /// The sample was not integrated.
    Rejected(OdometryRejection),
}

/// Turns header stamps into `Δt`, the one place that decides what a bad stamp or twist means.
///
/// Both the attractor network and the experience map own one, fed the same stream, so they agree.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct OdometryClock {
    /// Longest interval integrated as one step, seconds (default: `2.0`). Longer gaps are
    /// [`OdometryRejection::Gap`].
    pub max_gap_s: f64,
    previous: Option<Stamp>,
    /// Largest plausible `|v|`, m/s (default: [`OdometryClock::MAX_SPEED_MPS`]); faster samples are
    /// [`OdometryRejection::TooFast`].
    #[serde(default = "default_max_speed")]
    pub max_speed_mps: f64,
    /// Largest plausible `|ω|`, rad/s (default: [`OdometryClock::MAX_YAW_RATE_RAD_S`]); faster samples are
    /// [`OdometryRejection::TooFast`].
    #[serde(default = "default_max_yaw_rate")]
    pub max_yaw_rate_rad_s: f64,
    /// The factor every accepted forward speed is multiplied by (default: `1`): the odometry's distance
    /// calibration ([`OdometryParams::distance_scale`]). The speed limit applies to the speed as measured.
    #[serde(default = "default_distance_scale")]
    pub distance_scale: f64,
}

fn default_distance_scale() -> f64 {
    1.0
}

fn default_max_speed() -> f64 {
    OdometryClock::MAX_SPEED_MPS
}

fn default_max_yaw_rate() -> f64 {
    OdometryClock::MAX_YAW_RATE_RAD_S
}

impl Default for OdometryClock {
    fn default() -> Self {
        OdometryClock::new(2.0)
    }
}

impl OdometryClock {
    /// Default [`OdometryClock::max_speed_mps`]: 5 m/s, over ten times the iRat's top speed (≈ 0.4 m/s).
    pub const MAX_SPEED_MPS: f64 = 5.0;
    /// Default [`OdometryClock::max_yaw_rate_rad_s`]: 20 rad/s (about three turns a second).
    pub const MAX_YAW_RATE_RAD_S: f64 = 20.0;

    /// A clock that integrates intervals up to `max_gap_s` seconds, with the default speed limits.
    pub fn new(max_gap_s: f64) -> Self {
        OdometryClock {
            max_gap_s,
            previous: None,
            max_speed_mps: Self::MAX_SPEED_MPS,
            max_yaw_rate_rad_s: Self::MAX_YAW_RATE_RAD_S,
            distance_scale: 1.0,
        }
    }

    /// The same clock with the speed limits `max_speed_mps` (m/s) and `max_yaw_rate_rad_s` (rad/s).
    pub fn with_limits(mut self, max_speed_mps: f64, max_yaw_rate_rad_s: f64) -> Self {
        self.max_speed_mps = max_speed_mps;
        self.max_yaw_rate_rad_s = max_yaw_rate_rad_s;
        self
    }

    /// The stamp of the last accepted sample.
    pub fn previous(&self) -> Option<Stamp> {
        self.previous
    }

    /// Classifies `odo` and advances the clock.
    pub fn step(&mut self, odo: &Odometry) -> OdomStep {
        let Some(prev) = self.previous else {
            self.previous = Some(odo.stamp);
            return OdomStep::First;
        };
        if odo.stamp <= prev {
            return OdomStep::Rejected(OdometryRejection::NotIncreasing { previous: prev });
        }
        self.previous = Some(odo.stamp);
        if !odo.v.is_finite() || !odo.omega.is_finite() {
            return OdomStep::Rejected(OdometryRejection::NonFinite);
        }
        if odo.v.abs() > self.max_speed_mps || odo.omega.abs() > self.max_yaw_rate_rad_s {
            return OdomStep::Rejected(OdometryRejection::TooFast { v: odo.v, omega: odo.omega });
        }
        let dt = odo.stamp.seconds_since(prev);
        if dt > self.max_gap_s {
            return OdomStep::Rejected(OdometryRejection::Gap { seconds: dt });
        }
        OdomStep::Move { dt, v: odo.v * self.distance_scale, omega: odo.omega }
    }
}

/// How the attractor network and the experience map read the one odometry stream they both integrate:
/// from the same initial heading, with the same limits on what counts as motion, and the same loop-closure
/// model. One section of `config/irat.yaml` (`odometry`), given to both, so they cannot disagree.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields, default)]
pub struct OdometryParams {
    /// The experience map's heading at the first odometry sample (OpenRatSLAM `exp_initial_em_deg`): the
    /// experience map's accumulator starts facing it, and the grid integrates along `θ̂ + θ_0` with
    /// `θ_0 = exp_initial_em_deg − initial_hd_phase`, i.e. along the experience-map heading. Unit: degrees
    /// (default: `140.0`, the iRat value; OpenRatSLAM's code default is 90).
    pub exp_initial_em_deg: f64,
    /// Longest odometry interval integrated as one step; longer gaps are skipped
    /// ([`OdometryRejection::Gap`]). Unit: s (default: `2.0`).
    pub max_odometry_gap_s: f64,
    /// Largest plausible forward speed `|v|`; faster odometry is rejected as corrupt
    /// ([`OdometryRejection::TooFast`]) and counted. Unit: m/s (default: `5.0`, over ten times the iRat's
    /// top speed).
    pub max_speed_mps: f64,
    /// Largest plausible yaw rate `|ω|`; faster odometry is rejected as corrupt and counted. Unit: rad/s
    /// (default: `20.0`).
    pub max_yaw_rate_rad_s: f64,
    /// The odometry's distance calibration: every forward speed is multiplied by it before the attractor
    /// and the experience map integrate it (a wheel-diameter correction). Wheel odometry misreads distance
    /// by a constant factor (the real iRat by 5–12 %, the synthetic `irat` preset reads 8 % short), which
    /// no loop closure can observe, so the map comes out uniformly scaled and the grid phases do not tile
    /// the real space. Measure it once with ground truth: the `Sim(2)` scale `cogmap evaluate --truth`
    /// prints, times the value the run used (with the first 218 s of the synthetic bag's truth, as much as
    /// the real bag's overhead camera covers: 1.085). Within `[0.5, 2]` (default: `1.0`: odometry as it
    /// is, as OpenRatSLAM).
    pub distance_scale: f64,
    /// A loop closure keeps the robot where odometry puts it instead of moving it onto the matched
    /// experience (default: `true`; OpenRatSLAM: `false`). OpenRatSLAM restarts the odometry *at* the
    /// matched experience, which asserts that the robot stands exactly there; it stands wherever the view
    /// first matched, so that error enters both the closure link and the next link. With this on, the
    /// experience map's closure link runs from the experience the odometry counts from (the last one
    /// created, where the robot was exactly) to the matched one, and the odometry goes on counting from
    /// there; the attractor sets the network onto the phases of path integration alone since it was last
    /// set onto an experience (where the map puts the robot) instead of onto the matched experience's,
    /// and follows that experience through map corrections. It takes precedence over the attractor's
    /// `recalibrate_on_closure`; the experience map's `closure_weight_xy` then does not apply (its
    /// `closure_offset_along_m` and `closure_sigma_*` do).
    pub closure_keeps_odometry: bool,
}

impl Default for OdometryParams {
    fn default() -> Self {
        OdometryParams {
            exp_initial_em_deg: 140.0,
            max_odometry_gap_s: 2.0,
            max_speed_mps: OdometryClock::MAX_SPEED_MPS,
            max_yaw_rate_rad_s: OdometryClock::MAX_YAW_RATE_RAD_S,
            distance_scale: 1.0,
            closure_keeps_odometry: true,
        }
    }
}

/// An [`OdometryParams`] value out of range: `(key, value, bound)`.
#[derive(Debug, Clone, PartialEq)]
pub struct InvalidOdometryParam {
    /// The key, as in the YAML.
    pub key: &'static str,
    /// The rejected value.
    pub value: f64,
    /// What the value must be.
    pub bound: &'static str,
}

impl std::fmt::Display for InvalidOdometryParam {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "odometry parameter `{}` = {} must be {}", self.key, self.value, self.bound)
    }
}

impl std::error::Error for InvalidOdometryParam {}

impl OdometryParams {
    /// OpenRatSLAM's loop closure: the robot is moved onto the matched experience
    /// ([`closure_keeps_odometry`](Self::closure_keeps_odometry) off); everything else as `Default`.
    pub fn openratslam() -> OdometryParams {
        OdometryParams { closure_keeps_odometry: false, ..OdometryParams::default() }
    }

    /// The clock that applies these limits.
    pub fn clock(&self) -> OdometryClock {
        self.apply_to(OdometryClock::default())
    }

    /// `clock` (its last stamp kept, e.g. a saved one) with these limits and distance scale: the one place
    /// that says which of the parameters a clock carries.
    pub fn apply_to(&self, clock: OdometryClock) -> OdometryClock {
        OdometryClock {
            max_gap_s: self.max_odometry_gap_s,
            distance_scale: self.distance_scale,
            ..clock.with_limits(self.max_speed_mps, self.max_yaw_rate_rad_s)
        }
    }

    /// Checks every value.
    ///
    /// # Errors
    /// The first key out of range, with its bound.
    pub fn validate(&self) -> Result<(), InvalidOdometryParam> {
        let positive = "finite and > 0";
        for (key, value, ok, bound) in [
            ("exp_initial_em_deg", self.exp_initial_em_deg, true, "finite"),
            ("max_odometry_gap_s", self.max_odometry_gap_s, self.max_odometry_gap_s > 0.0, positive),
            ("max_speed_mps", self.max_speed_mps, self.max_speed_mps > 0.0, positive),
            ("max_yaw_rate_rad_s", self.max_yaw_rate_rad_s, self.max_yaw_rate_rad_s > 0.0, positive),
            ("distance_scale", self.distance_scale, (0.5..=2.0).contains(&self.distance_scale), "in [0.5, 2]"),
        ] {
            if !(ok && value.is_finite()) {
                return Err(InvalidOdometryParam { key, value, bound });
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    fn o(t: f64, v: f64) -> Odometry {
        Odometry::new(Stamp::from_secs_f64(t), v, 0.0)
    }
    #[test]
    fn classifies_bad_samples() {
        let mut c = OdometryClock::new(2.0);
        assert_eq!(c.step(&o(10.0, 0.1)), OdomStep::First);
        assert!(matches!(c.step(&o(10.05, 0.1)), OdomStep::Move { dt, .. } if (dt - 0.05).abs() < 1e-9));
        assert!(matches!(c.step(&o(10.0, 0.1)), OdomStep::Rejected(OdometryRejection::NotIncreasing { .. })));
        assert_eq!(c.step(&o(10.1, f64::NAN)), OdomStep::Rejected(OdometryRejection::NonFinite));
        assert!(
            matches!(c.step(&o(15.0, 0.1)), OdomStep::Rejected(OdometryRejection::Gap { seconds }) if (seconds - 4.9).abs() < 1e-9)
        );
        assert!(matches!(c.step(&o(15.05, 0.1)), OdomStep::Move { dt, .. } if (dt - 0.05).abs() < 1e-9));
        assert_eq!(c.step(&o(15.1, 1e300)), OdomStep::Rejected(OdometryRejection::TooFast { v: 1e300, omega: 0.0 }));
        assert!(matches!(c.step(&o(15.15, -4.9)), OdomStep::Move { v, .. } if v == -4.9));
        let mut c = OdometryClock::new(2.0).with_limits(1.0, 0.5);
        c.step(&o(0.0, 0.0));
        let spin = Odometry::new(Stamp::from_secs_f64(0.1), 0.0, -0.6);
        assert!(matches!(c.step(&spin), OdomStep::Rejected(OdometryRejection::TooFast { .. })));
    }

    #[test]
    fn odometry_params_validate_naming_the_key_and_build_their_clock() {
        assert_eq!(OdometryParams::default().validate(), Ok(()));
        let e = OdometryParams { max_speed_mps: 0.0, ..OdometryParams::default() }.validate().unwrap_err();
        assert_eq!(e.to_string(), "odometry parameter `max_speed_mps` = 0 must be finite and > 0");
        let e = OdometryParams { exp_initial_em_deg: f64::NAN, ..OdometryParams::default() }.validate().unwrap_err();
        assert_eq!(e.key, "exp_initial_em_deg");
        let c =
            OdometryParams { max_odometry_gap_s: 0.5, max_yaw_rate_rad_s: 1.5, ..OdometryParams::default() }.clock();
        assert_eq!((c.max_gap_s, c.max_speed_mps, c.max_yaw_rate_rad_s), (0.5, 5.0, 1.5));
        assert!(!OdometryParams::openratslam().closure_keeps_odometry);
        for bad in [0.4, 2.5, f64::NAN] {
            let e = OdometryParams { distance_scale: bad, ..OdometryParams::default() }.validate().unwrap_err();
            assert_eq!(e.key, "distance_scale", "{bad}");
        }
    }

    #[test]
    fn the_distance_scale_multiplies_the_speed_after_the_speed_limit() {
        let mut c = OdometryParams { distance_scale: 1.085, max_speed_mps: 1.0, ..OdometryParams::default() }.clock();
        c.step(&o(0.0, 0.0));
        assert!(matches!(c.step(&o(0.1, 0.2)), OdomStep::Move { v, .. } if (v - 0.217).abs() < 1e-12));
        // 0.95 m/s is within the limit as measured, though 1.03 m/s after the scale
        assert!(matches!(c.step(&o(0.2, 0.95)), OdomStep::Move { v, .. } if (v - 1.03075).abs() < 1e-12));
        assert!(matches!(c.step(&o(0.3, 1.01)), OdomStep::Rejected(OdometryRejection::TooFast { v, .. }) if v == 1.01));
        // a saved clock takes the current parameters and keeps its last stamp
        let restored = OdometryParams::default().apply_to(c.clone());
        assert_eq!((restored.previous(), restored.distance_scale, restored.max_speed_mps), (c.previous(), 1.0, 5.0));
        // a clock saved before the scale existed reads back with the scale 1
        let json = r#"{"max_gap_s": 2.0, "previous": null}"#;
        assert_eq!(serde_json::from_str::<OdometryClock>(json).unwrap().distance_scale, 1.0);
    }
}
