//! The odometry error model and the exact arc integration of a twist.
use crate::config::OdometryNoise;
use cogmap_core::{angle, Pose2};
use rand::Rng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};

/// Integrates a constant twist `(v, ω)` over `dt` seconds along the exact arc:
///
/// ```text
/// θ' = θ + ω·Δt
/// x' = x + (v/ω)(sin θ' − sin θ),   y' = y − (v/ω)(cos θ' − cos θ)     (ω ≠ 0; a straight line if ω = 0)
/// ```
pub fn integrate_arc(p: Pose2, v: f64, omega: f64, dt: f64) -> Pose2 {
    let dth = omega * dt;
    let th1 = p.theta + dth;
    if dth.abs() < 1e-9 {
        let m = p.theta + dth / 2.0;
        Pose2::new(p.x + v * dt * m.cos(), p.y + v * dt * m.sin(), angle::wrap_pi(th1))
    } else {
        let r = v / omega;
        Pose2::new(p.x + r * (th1.sin() - p.theta.sin()), p.y - r * (th1.cos() - p.theta.cos()), angle::wrap_pi(th1))
    }
}

/// The inverse of [`integrate_arc`]: the constant twist that moves `from` to (the heading of) `to`
/// in `dt` seconds, with `Δθ` taken unwrapped from `dtheta`. The arc length comes from the chord,
/// `s = c·(Δθ/2)/sin(Δθ/2)`; the sign of `v` is that of the chord's forward component.
pub fn arc_twist(from: Pose2, to: Pose2, dtheta: f64, dt: f64) -> (f64, f64) {
    let (dx, dy) = (to.x - from.x, to.y - from.y);
    let c = dx.hypot(dy);
    let half = dtheta / 2.0;
    let s = if half.abs() < 1e-9 { c } else { c * half / half.sin() };
    let forward = dx * (from.theta + half).cos() + dy * (from.theta + half).sin();
    (s.copysign(if forward < 0.0 { -1.0 } else { 1.0 }) / dt, dtheta / dt)
}

/// Wheel odometry with the iRat's drift (see [`OdometryNoise`] for the equations): turns the true
/// twist of each interval into the measured one and integrates the measured twist into the
/// `odom`-frame pose (starting at the origin).
#[derive(Debug, Clone)]
pub struct OdometryModel {
    noise: OdometryNoise,
    k_omega: f64,
    bias: f64,
    rng: ChaCha8Rng,
    pose: Pose2,
}

impl OdometryModel {
    /// A model with the run's yaw-rate scale `k_ω = k_ω0 + N(0, σ_kω²)` drawn from `rng`.
    pub fn new(noise: &OdometryNoise, mut rng: ChaCha8Rng) -> Self {
        let k_omega = noise.k_omega + noise.k_omega_sigma * rng.sample::<f64, _>(StandardNormal);
        OdometryModel { noise: *noise, k_omega, bias: noise.b_omega, rng, pose: Pose2::default() }
    }

    /// The run's yaw-rate scale `k_ω`.
    pub fn k_omega(&self) -> f64 {
        self.k_omega
    }

    /// The current yaw-rate bias `b_ω`, rad/s.
    pub fn bias(&self) -> f64 {
        self.bias
    }

    /// The integrated odometry pose in the `odom` frame.
    pub fn pose(&self) -> Pose2 {
        self.pose
    }

    /// Measures the true twist `(v, ω)` of an interval of `dt` seconds (the bias first random-walks
    /// by `dt`), integrates the measurement over `dt` and returns `(v_odo, ω_odo)`.
    pub fn measure(&mut self, v: f64, omega: f64, dt: f64) -> (f64, f64) {
        let n = &self.noise;
        let z = |rng: &mut ChaCha8Rng| -> f64 { StandardNormal.sample(rng) };
        self.bias += n.b_omega_walk * dt.max(0.0).sqrt() * z(&mut self.rng);
        let v_odo = n.k_v * v * (1.0 + n.sigma_v * z(&mut self.rng));
        let w_odo = self.k_omega * omega + self.bias + n.sigma_omega * z(&mut self.rng);
        if dt > 0.0 {
            self.pose = integrate_arc(self.pose, v_odo, w_odo, dt);
        }
        (v_odo, w_odo)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::Preset;
    use rand::SeedableRng;

    #[test]
    fn arc_twist_inverts_integrate_arc() {
        let p = Pose2::new(0.3, -0.2, 2.9);
        for (v, w) in [(0.1, 0.0), (0.1, 0.8), (0.07, -1.0), (0.0, 0.5)] {
            let q = integrate_arc(p, v, w, 0.05);
            let (v2, w2) = arc_twist(p, q, w * 0.05, 0.05);
            assert!((v2 - v).abs() < 1e-9 && (w2 - w).abs() < 1e-9, "{v} {w} → {v2} {w2}");
        }
        // A full circle of radius 0.1 m comes back to the start.
        let mut q = Pose2::default();
        for _ in 0..100 {
            q = integrate_arc(q, 0.1 * std::f64::consts::TAU / 5.0, std::f64::consts::TAU / 5.0, 0.05);
        }
        assert!(q.x.hypot(q.y) < 1e-9);
    }

    #[test]
    fn ideal_model_is_exact() {
        let mut m = OdometryModel::new(&OdometryNoise::preset(Preset::Ideal), ChaCha8Rng::seed_from_u64(1));
        assert_eq!(m.measure(0.1, 0.3, 0.05), (0.1, 0.3));
        assert_eq!(m.k_omega(), 1.0);
        assert_eq!(m.bias(), 0.0);
    }
}
