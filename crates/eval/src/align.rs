//! Umeyama alignment in the plane: the rigid (SE(2)) or similarity (Sim(2)) transform that best maps
//! an estimated trajectory onto ground truth in the least-squares sense.
use cogmap_core::Pose2;
use serde::{Deserialize, Serialize};

/// `p ↦ s·R(θ)·p + t`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Similarity2 {
    /// Scale `s` (1 for SE(2)).
    pub scale: f64,
    /// Rotation `θ`, radians.
    pub rotation_rad: f64,
    /// Translation `t`, metres.
    pub translation: [f64; 2],
}

impl Similarity2 {
    /// The identity.
    pub const IDENTITY: Similarity2 = Similarity2 { scale: 1.0, rotation_rad: 0.0, translation: [0.0, 0.0] };

    /// Applies the transform to a point.
    pub fn apply(&self, p: [f64; 2]) -> [f64; 2] {
        let (s, c) = self.rotation_rad.sin_cos();
        [
            self.scale * (c * p[0] - s * p[1]) + self.translation[0],
            self.scale * (s * p[0] + c * p[1]) + self.translation[1],
        ]
    }

    /// Applies the transform to a pose (the heading turns by the rotation).
    pub fn apply_pose(&self, p: Pose2) -> Pose2 {
        let [x, y] = self.apply([p.x, p.y]);
        Pose2::new(x, y, cogmap_core::angle::wrap_pi(p.theta + self.rotation_rad))
    }

    /// The inverse transform. `scale` must be non-zero.
    pub fn inverse(&self) -> Similarity2 {
        let inv = Similarity2 { scale: 1.0 / self.scale, rotation_rad: -self.rotation_rad, translation: [0.0, 0.0] };
        let [tx, ty] = inv.apply(self.translation);
        Similarity2 { translation: [-tx, -ty], ..inv }
    }
}

/// Which transform group [`umeyama`] fits.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Alignment {
    /// Rotation and translation.
    Se2,
    /// Rotation, translation and scale.
    Sim2,
}

/// Umeyama's closed form (Umeyama 1991, as in evo's `--align` / `--align --correct_scale`) in 2-D:
/// minimises `Σ‖gtᵢ − (s·R·estᵢ + t)‖²` over rotations `R` (no reflections), `t`, and for
/// [`Alignment::Sim2`] `s`.
///
/// ```text
/// P = est − mean(est),  G = gt − mean(gt)
/// θ = atan2(Σ Pₓ·G_y − P_y·Gₓ, Σ Pₓ·Gₓ + P_y·G_y),  s = √(a² + b²) / Σ‖P‖²,  t = mean(gt) − s·R·mean(est)
/// ```
/// Returns `None` for fewer than two pairs or when the estimate has no spread.
pub fn umeyama(est: &[[f64; 2]], gt: &[[f64; 2]], alignment: Alignment) -> Option<Similarity2> {
    let n = est.len().min(gt.len());
    if n < 2 {
        return None;
    }
    let mean = |v: &[[f64; 2]]| {
        let (sx, sy) = v[..n].iter().fold((0.0, 0.0), |(sx, sy), p| (sx + p[0], sy + p[1]));
        [sx / n as f64, sy / n as f64]
    };
    let (me, mg) = (mean(est), mean(gt));
    let (mut a, mut b, mut var) = (0.0, 0.0, 0.0);
    for (e, g) in est.iter().zip(gt).take(n) {
        let (px, py) = (e[0] - me[0], e[1] - me[1]);
        let (gx, gy) = (g[0] - mg[0], g[1] - mg[1]);
        a += px * gx + py * gy;
        b += px * gy - py * gx;
        var += px * px + py * py;
    }
    if var <= f64::EPSILON * n as f64 {
        return None;
    }
    let rotation_rad = b.atan2(a);
    let scale = match alignment {
        Alignment::Se2 => 1.0,
        Alignment::Sim2 => a.hypot(b) / var,
    };
    let rotated = Similarity2 { scale, rotation_rad, translation: [0.0, 0.0] }.apply(me);
    Some(Similarity2 { scale, rotation_rad, translation: [mg[0] - rotated[0], mg[1] - rotated[1]] })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cloud() -> Vec<[f64; 2]> {
        (0..40).map(|i| f64::from(i) * 0.37).map(|t| [t.cos() * 2.0 + 0.1 * t, (1.3 * t).sin()]).collect()
    }

    #[test]
    fn recovers_a_known_similarity_and_its_inverse() {
        let truth = Similarity2 { scale: 1.7, rotation_rad: 2.5, translation: [3.0, -1.0] };
        let est = cloud();
        let gt: Vec<_> = est.iter().map(|&p| truth.apply(p)).collect();
        let sim = umeyama(&est, &gt, Alignment::Sim2).unwrap();
        assert!((sim.scale - 1.7).abs() < 1e-12 && (sim.rotation_rad - 2.5).abs() < 1e-12);
        assert!((sim.translation[0] - 3.0).abs() < 1e-12 && (sim.translation[1] + 1.0).abs() < 1e-12);
        let se = umeyama(&est, &gt, Alignment::Se2).unwrap();
        assert_eq!(se.scale, 1.0);
        assert!((se.rotation_rad - 2.5).abs() < 1e-12, "the best rotation does not depend on scale");
        let back = truth.inverse().apply(truth.apply([0.3, -0.4]));
        assert!((back[0] - 0.3).abs() < 1e-12 && (back[1] + 0.4).abs() < 1e-12);
        assert!(umeyama(&est[..1], &gt[..1], Alignment::Se2).is_none());
    }
}
