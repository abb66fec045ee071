//! Shared by the integration tests: a minimal experience map with a perfect optimiser, and the
//! coherence measure.
#![allow(dead_code)]
use cogmap_core::angle::{signed_delta, weighted_circular_mean, wrap_pi};
use cogmap_core::{ActionKind, CorrectionEntry, MapCorrection, Pose2, TopologicalAction};

/// The experience map of OpenRatSLAM with a perfect optimiser: experiences are placed by odometry from
/// the current experience, and every loop closure moves every experience to its true pose.
pub struct MiniMap {
    /// Each optimisation also translates the whole map by this much times (sin j, cos j), j = the
    /// optimisation count: a solution that is right up to a gauge that moves, as a real one does.
    gauge_m: f64,
    optimisations: usize,
    pub created: Vec<Pose2>,
    truth: Vec<Pose2>,
    current: Vec<Pose2>,
    cur: usize,
    accum: Pose2,
}

impl MiniMap {
    /// A map whose first experience will be at `start` plus the odometry before it.
    pub fn new(start: Pose2, gauge_m: f64) -> Self {
        MiniMap { gauge_m, optimisations: 0, created: vec![], truth: vec![], current: vec![], cur: 0, accum: start }
    }
    /// OpenRatSLAM's `on_odo`.
    pub fn on_odometry(&mut self, v: f64, omega: f64, dt: f64) {
        self.accum.theta = wrap_pi(self.accum.theta + omega * dt);
        self.accum.x += v * dt * self.accum.theta.cos();
        self.accum.y += v * dt * self.accum.theta.sin();
    }
    fn set(&mut self, id: usize, rel: f64) {
        self.cur = id;
        let p = self.current[id];
        self.accum = Pose2::new(0.0, 0.0, wrap_pi(p.theta + rel));
    }
    /// OpenRatSLAM's action handling; returns the correction after a loop closure.
    pub fn on_action(&mut self, a: &TopologicalAction, truth: Pose2) -> Option<MapCorrection> {
        match a.kind {
            ActionKind::CreateNode => {
                let base = self.current.get(self.cur).copied().unwrap_or_default();
                let p = Pose2::new(base.x + self.accum.x, base.y + self.accum.y, self.accum.theta);
                self.created.push(p);
                self.current.push(p);
                self.truth.push(truth);
                self.set(a.dest_id as usize, 0.0);
                None
            }
            ActionKind::CreateEdge => {
                self.optimisations += 1;
                let j = self.optimisations as f64;
                let (gx, gy) = (self.gauge_m * j.sin(), self.gauge_m * j.cos());
                self.current = self.truth.iter().map(|p| Pose2::new(p.x + gx, p.y + gy, p.theta)).collect();
                self.set(a.dest_id as usize, a.relative_rad);
                let entries = (0..self.created.len())
                    .map(|i| CorrectionEntry { id: i as u32, created: self.created[i], optimised: self.current[i] })
                    .collect();
                Some(MapCorrection { stamp: a.stamp, entries })
            }
            ActionKind::SetNode => None,
        }
    }
}

/// Circular RMS residual of `phase_n − gain·coordinate_n` about its circular mean (rad).
pub fn coherence(samples: impl Iterator<Item = (f64, f64)>, gain: f64) -> f64 {
    let r: Vec<f64> = samples.map(|(phase, coord)| wrap_pi(phase - gain * coord)).collect();
    let c = weighted_circular_mean(r.iter().map(|&x| (x, 1.0))).unwrap_or(0.0);
    (r.iter().map(|&x| signed_delta(c, x).powi(2)).sum::<f64>() / r.len() as f64).sqrt()
}
