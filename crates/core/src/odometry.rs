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
        /// Forward speed, m/s.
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
        OdomStep::Move { dt, v: odo.v, omega: odo.omega }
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
}
