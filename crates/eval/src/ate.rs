//! Absolute trajectory error of experience positions after alignment.
use super::align::{umeyama, Alignment, Similarity2};
use serde::{Deserialize, Serialize};

/// Statistics of the position errors `‖gtᵢ − T(estᵢ)‖`, metres (the names of evo's APE statistics).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct AteStats {
    /// Root mean square error.
    pub rmse: f64,
    /// Mean error.
    pub mean: f64,
    /// Median error.
    pub median: f64,
    /// Largest error.
    pub max: f64,
    /// Pairs measured.
    pub n: usize,
}

/// ATE after one alignment.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct AlignedAte {
    /// The fitted transform, estimate → ground truth.
    pub transform: Similarity2,
    /// The errors after applying it.
    pub stats: AteStats,
}

/// ATE after SE(2) and after Sim(2) alignment (evo's `--align` and `--align --correct_scale`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Ate {
    /// Rigid alignment.
    pub se2: AlignedAte,
    /// Similarity alignment; `transform.scale` is the estimate's scale error.
    pub sim2: AlignedAte,
}

/// Error statistics of `est` mapped by `t` against `gt`; `None` for no pairs.
pub fn stats(est: &[[f64; 2]], gt: &[[f64; 2]], t: &Similarity2) -> Option<AteStats> {
    let mut e: Vec<f64> = est
        .iter()
        .zip(gt)
        .map(|(&p, g)| {
            let q = t.apply(p);
            (q[0] - g[0]).hypot(q[1] - g[1])
        })
        .collect();
    if e.is_empty() {
        return None;
    }
    let n = e.len();
    let rmse = (e.iter().map(|x| x * x).sum::<f64>() / n as f64).sqrt();
    let mean = e.iter().sum::<f64>() / n as f64;
    e.sort_by(f64::total_cmp);
    let median = if n % 2 == 1 { e[n / 2] } else { 0.5 * (e[n / 2 - 1] + e[n / 2]) };
    Some(AteStats { rmse, mean, median, max: e[n - 1], n })
}

/// ATE of `est` against `gt` (paired by index) after Umeyama alignment; `None` for fewer than two
/// pairs or an estimate with no spread.
pub fn ate(est: &[[f64; 2]], gt: &[[f64; 2]]) -> Option<Ate> {
    let aligned = |a| {
        let transform = umeyama(est, gt, a)?;
        Some(AlignedAte { transform, stats: stats(est, gt, &transform)? })
    };
    Some(Ate { se2: aligned(Alignment::Se2)?, sim2: aligned(Alignment::Sim2)? })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_rigid_copy_has_zero_error_and_a_scaled_copy_needs_sim2() {
        let est: Vec<[f64; 2]> = (0..30).map(|i| f64::from(i) * 0.2).map(|t| [t, (2.0 * t).sin()]).collect();
        let rigid = Similarity2 { scale: 1.0, rotation_rad: -1.2, translation: [5.0, 2.0] };
        let gt: Vec<_> = est.iter().map(|&p| rigid.apply(p)).collect();
        let a = ate(&est, &gt).unwrap();
        assert!(a.se2.stats.rmse < 1e-12 && a.se2.stats.max < 1e-12 && a.sim2.stats.rmse < 1e-12);
        assert!((a.sim2.transform.scale - 1.0).abs() < 1e-12);

        let scaled = Similarity2 { scale: 0.8, ..rigid };
        let gt: Vec<_> = est.iter().map(|&p| scaled.apply(p)).collect();
        let a = ate(&est, &gt).unwrap();
        assert!((a.sim2.transform.scale - 0.8).abs() < 1e-12 && a.sim2.stats.rmse < 1e-12);
        assert!(a.se2.stats.rmse > 0.1, "a 20% scale error is not rigid: {}", a.se2.stats.rmse);
    }

    #[test]
    fn statistics_of_known_errors() {
        let est = [[0.0, 0.0], [0.0, 0.0], [0.0, 0.0], [0.0, 0.0]];
        let gt = [[1.0, 0.0], [0.0, 2.0], [3.0, 0.0], [0.0, 4.0]];
        let s = stats(&est, &gt, &Similarity2::IDENTITY).unwrap();
        assert!((s.rmse - 7.5f64.sqrt()).abs() < 1e-12);
        assert_eq!((s.mean, s.median, s.max, s.n), (2.5, 2.5, 4.0, 4));
    }
}
