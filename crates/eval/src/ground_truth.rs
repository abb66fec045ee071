//! Ground truth as a function of time: linear interpolation of `/overhead/pose` between samples.
use cogmap_core::{angle, Pose2, Stamp};
use cogmap_pipeline::GroundTruthSample;

/// Ground-truth poses sorted by stamp, interpolated at any stamp between two close samples.
#[derive(Debug, Clone, Default)]
pub struct GroundTruth {
    samples: Vec<GroundTruthSample>,
    max_gap_s: f64,
}

impl GroundTruth {
    /// Sorts `samples` by stamp (dropping repeated stamps and non-finite poses); an interpolation
    /// bridges at most `max_gap_s` seconds between two samples.
    pub fn new(samples: &[GroundTruthSample], max_gap_s: f64) -> Self {
        let mut samples: Vec<GroundTruthSample> = samples
            .iter()
            .copied()
            .filter(|s| s.pose.x.is_finite() && s.pose.y.is_finite() && s.pose.theta.is_finite())
            .collect();
        samples.sort_by_key(|s| s.stamp);
        samples.dedup_by_key(|s| s.stamp);
        GroundTruth { samples, max_gap_s }
    }

    /// The number of samples.
    pub fn len(&self) -> usize {
        self.samples.len()
    }

    /// `true` when there are no samples.
    pub fn is_empty(&self) -> bool {
        self.samples.is_empty()
    }

    /// The pose at `t`: linear in position, along the shorter arc in heading. `None` outside the
    /// samples' time span or across a gap longer than `max_gap_s` (tracking lost).
    pub fn at(&self, t: Stamp) -> Option<Pose2> {
        let i = self.samples.partition_point(|s| s.stamp < t);
        let after = self.samples.get(i)?;
        if after.stamp == t {
            return Some(after.pose);
        }
        let before = self.samples.get(i.checked_sub(1)?)?;
        let span = after.stamp.seconds_since(before.stamp);
        if span > self.max_gap_s {
            return None;
        }
        let f = t.seconds_since(before.stamp) / span;
        let (a, b) = (before.pose, after.pose);
        Some(Pose2::new(
            a.x + f * (b.x - a.x),
            a.y + f * (b.y - a.y),
            angle::wrap_pi(a.theta + f * angle::signed_delta(a.theta, b.theta)),
        ))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::PI;

    fn s(t: f64, x: f64, th: f64) -> GroundTruthSample {
        GroundTruthSample { stamp: Stamp::from_secs_f64(t), pose: Pose2::new(x, 2.0 * x, th) }
    }

    #[test]
    fn interpolates_position_and_heading_across_the_wrap() {
        let gt = GroundTruth::new(&[s(2.0, 1.0, -PI + 0.1), s(1.0, 0.0, PI - 0.1), s(5.0, 9.0, 0.0)], 1.5);
        let p = gt.at(Stamp::from_secs_f64(1.25)).unwrap();
        assert!((p.x - 0.25).abs() < 1e-9 && (p.y - 0.5).abs() < 1e-9);
        assert!((angle::wrap_pi(p.theta - (PI - 0.05))).abs() < 1e-9, "{}", p.theta);
        assert_eq!(gt.at(Stamp::from_secs_f64(2.0)).unwrap().x, 1.0);
        assert!(gt.at(Stamp::from_secs_f64(3.0)).is_none(), "a 3 s gap is not bridged");
        assert!(gt.at(Stamp::from_secs_f64(0.5)).is_none());
        assert!(gt.at(Stamp::from_secs_f64(5.5)).is_none());
    }
}
