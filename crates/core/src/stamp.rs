use serde::{Deserialize, Serialize};
use std::fmt;

/// A header time stamp, in integer nanoseconds since the Unix epoch (ROS `time`).
///
/// Integer nanoseconds give an exact total order, so "odometry up to a template's stamp, then the
/// template" never depends on floating-point ties. Convert to seconds only for `Δt`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Default, Serialize, Deserialize)]
pub struct Stamp(pub i64);

impl Stamp {
    /// A stamp from whole seconds and nanoseconds (the two fields of a ROS `time`).
    pub fn from_sec_nsec(sec: u32, nsec: u32) -> Self {
        Stamp(i64::from(sec) * 1_000_000_000 + i64::from(nsec))
    }
    /// A stamp from floating-point seconds (rounded to the nearest nanosecond).
    pub fn from_secs_f64(s: f64) -> Self {
        Stamp((s * 1e9).round() as i64)
    }
    /// Nanoseconds since the epoch.
    pub fn nanos(self) -> i64 {
        self.0
    }
    /// Seconds since the epoch, as `f64`.
    pub fn secs_f64(self) -> f64 {
        self.0 as f64 * 1e-9
    }
    /// `self − earlier` in seconds.
    pub fn seconds_since(self, earlier: Stamp) -> f64 {
        (self.0 - earlier.0) as f64 * 1e-9
    }
    /// The `(sec, nsec)` pair of a ROS `time`; stamps before the epoch clamp to 0.
    pub fn to_sec_nsec(self) -> (u32, u32) {
        let n = self.0.max(0);
        ((n / 1_000_000_000).min(i64::from(u32::MAX)) as u32, (n % 1_000_000_000) as u32)
    }
}

impl fmt::Display for Stamp {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let (s, ns) = self.to_sec_nsec();
        write!(f, "{s}.{ns:09}")
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    #[test]
    fn sec_nsec_round_trip() {
        let s = Stamp::from_sec_nsec(1_322_458_898, 123_456_789);
        assert_eq!(s.to_sec_nsec(), (1_322_458_898, 123_456_789));
        assert_eq!(s.to_string(), "1322458898.123456789");
        assert!((Stamp::from_sec_nsec(2, 500_000_000).seconds_since(Stamp::from_sec_nsec(1, 0)) - 1.5).abs() < 1e-12);
    }
}
