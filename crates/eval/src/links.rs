//! How far each link of the map is from ground truth: what the map was told, axis by axis.
//!
//! A link `i → j` asserts the pose of `j` in the frame of `i`. Ground truth at the two experiences'
//! creation stamps gives the true one; the error is taken in the frame of `j` (the robot's frame at
//! the link's end: `along` its heading, `across` to the left) and in heading. For a loop closure this
//! is the error of the closure offset (where the robot was taken to be relative to the matched
//! experience; OpenRatSLAM takes zero), plus the odometry since the link's start.
use super::GroundTruth;
use cogmap_core::{angle, Pose2};
use cogmap_pipeline::{Experience, Link};
use serde::{Deserialize, Serialize};
use std::collections::HashMap;

/// The tolerances of [`LinkErrors::within`], metres.
pub const LINK_TOLERANCES_M: [f64; 3] = [0.02, 0.05, 0.10];

/// Mean and standard deviation of one error axis.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct MeanSd {
    /// Mean.
    pub mean: f64,
    /// Standard deviation (population).
    pub sd: f64,
}

impl MeanSd {
    /// Of `v` (zeros when empty).
    pub fn of(v: &[f64]) -> MeanSd {
        if v.is_empty() {
            return MeanSd::default();
        }
        let n = v.len() as f64;
        let mean = v.iter().sum::<f64>() / n;
        let var = v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / n;
        MeanSd { mean, sd: var.sqrt() }
    }
}

/// The errors of a set of links against ground truth.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct LinkErrors {
    /// Links with ground truth at both ends.
    pub n: usize,
    /// Position error along the robot's heading at the link's end, metres (positive: the link puts
    /// `to` ahead of where it is).
    pub along_m: MeanSd,
    /// Position error across it (to the left), metres.
    pub across_m: MeanSd,
    /// Heading error, radians.
    pub heading_rad: MeanSd,
    /// Fraction of the links whose position error is within each of [`LINK_TOLERANCES_M`]:
    /// `(tolerance, fraction)`.
    pub within: [(f64, f64); 3],
}

/// The error of the pose `delta` asserts for `to` in the frame of `from`, against ground truth
/// `(gt_from, gt_to)`: `(along, across, heading)` in the frame of `gt_to`.
pub fn link_error(delta: &Pose2, gt_from: &Pose2, gt_to: &Pose2) -> [f64; 3] {
    let truth = gt_from.between(gt_to);
    let (ex, ey) = (delta.x - truth.x, delta.y - truth.y);
    let (s, c) = truth.theta.sin_cos();
    [c * ex + s * ey, -s * ex + c * ey, angle::signed_delta(truth.theta, delta.theta)]
}

/// The error of every link against ground truth at its experiences' creation stamps ([`link_error`]), in
/// link order (`None` without ground truth at both ends): the input of [`link_errors`] and
/// [`revisit_correlation`], computed once per evaluation.
pub fn errors_vs_truth(links: &[Link], experiences: &[Experience], gt: &GroundTruth) -> Vec<Option<[f64; 3]>> {
    let at: HashMap<u32, Pose2> = experiences.iter().filter_map(|e| Some((e.id, gt.at(e.stamp)?))).collect();
    links
        .iter()
        .map(|l| {
            let (a, b) = (at.get(&l.from)?, at.get(&l.to)?);
            let delta = Pose2::new(l.d * l.heading_rad.cos(), l.d * l.heading_rad.sin(), l.facing_rad);
            Some(link_error(&delta, a, b))
        })
        .collect()
}

/// How alike the errors of consecutive loop closures of one revisit are: the pairs
/// [`cogmap_expmap::revisit::pairs`] finds (the pairs whose information the map scales) and the Pearson
/// correlation of their two errors on each axis, the `ρ` of `expmap.closure_correlation_*`.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct RevisitCorrelation {
    /// Pairs with ground truth at every end.
    pub pairs: usize,
    /// Lag-one correlation of the along-track errors.
    pub along: f64,
    /// Of the across-track errors.
    pub across: f64,
    /// Of the heading errors.
    pub heading: f64,
}

/// [`RevisitCorrelation`] of `links`, whose errors against ground truth are `errors` ([`errors_vs_truth`]).
pub fn revisit_correlation(links: &[Link], errors: &[Option<[f64; 3]>]) -> RevisitCorrelation {
    let pairs: Vec<([f64; 3], [f64; 3])> =
        cogmap_expmap::revisit::pairs(links).into_iter().filter_map(|(a, b)| Some((errors[a]?, errors[b]?))).collect();
    let axis = |k: usize| {
        let (x, y): (Vec<f64>, Vec<f64>) = pairs.iter().map(|(a, b)| (a[k], b[k])).unzip();
        pearson(&x, &y)
    };
    RevisitCorrelation { pairs: pairs.len(), along: axis(0), across: axis(1), heading: axis(2) }
}

/// How much of the loop closures' error one revisit shares: the one-way random-effects analysis of
/// variance of the errors grouped by revisit ([`cogmap_expmap::revisit::revisits`], the grouping of the
/// map's offset vertices), per axis. With `k` revisits of at least two closures, `N` closures in them,
///
/// ```text
/// MS_within = Σ_r Σ_i (e_ri − ē_r)² / (N − k),   MS_between = Σ_r n_r (ē_r − ē)² / (k − 1)
/// σ_i² = MS_within,   σ_c² = max(0, MS_between − MS_within) / n₀,   n₀ = (N − Σ n_r²/N) / (k − 1)
/// ```
///
/// `σ_c` is the `closure_revisit_sigma_*` of `expmap.closure_revisit_offset`, `σ_i` a closure's own.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct RevisitComponents {
    /// Revisits with at least two closures with ground truth (`k`).
    pub revisits: usize,
    /// Closures in them (`N`).
    pub closures: usize,
    /// `σ_c` along, across, heading (metres, metres, radians).
    pub common: [f64; 3],
    /// `σ_i` along, across, heading.
    pub own: [f64; 3],
}

/// [`RevisitComponents`] of `links`, whose errors against ground truth are `errors` ([`errors_vs_truth`]).
pub fn revisit_components(links: &[Link], errors: &[Option<[f64; 3]>]) -> RevisitComponents {
    let mut groups: Vec<Vec<[f64; 3]>> = Vec::new();
    for (r, e) in cogmap_expmap::revisit::revisits(links).into_iter().zip(errors) {
        if let (Some(r), Some(e)) = (r, e) {
            if groups.len() <= r {
                groups.resize(r + 1, Vec::new());
            }
            groups[r].push(*e);
        }
    }
    groups.retain(|g| g.len() >= 2);
    let k = groups.len();
    let n: usize = groups.iter().map(Vec::len).sum();
    if k < 2 {
        return RevisitComponents { revisits: k, closures: n, ..Default::default() };
    }
    let (kf, nf) = (k as f64, n as f64);
    let n0 = (nf - groups.iter().map(|g| (g.len() as f64).powi(2)).sum::<f64>() / nf) / (kf - 1.0);
    let axis = |a: usize| {
        let mean = |g: &[[f64; 3]]| g.iter().map(|e| e[a]).sum::<f64>() / g.len() as f64;
        let grand = groups.iter().flatten().map(|e| e[a]).sum::<f64>() / nf;
        let within: f64 = groups.iter().map(|g| g.iter().map(|e| (e[a] - mean(g)).powi(2)).sum::<f64>()).sum();
        let between: f64 = groups.iter().map(|g| g.len() as f64 * (mean(g) - grand).powi(2)).sum();
        let (msw, msb) = (within / (nf - kf), between / (kf - 1.0));
        (((msb - msw).max(0.0) / n0).sqrt(), msw.sqrt())
    };
    let c = [axis(0), axis(1), axis(2)];
    RevisitComponents { revisits: k, closures: n, common: c.map(|x| x.0), own: c.map(|x| x.1) }
}

/// Pearson's correlation of `x` and `y` (0 when either is constant or there are fewer than 2 pairs).
fn pearson(x: &[f64], y: &[f64]) -> f64 {
    let (mx, my) = (MeanSd::of(x), MeanSd::of(y));
    if x.len() < 2 || mx.sd == 0.0 || my.sd == 0.0 {
        return 0.0;
    }
    let cov = x.iter().zip(y).map(|(a, b)| (a - mx.mean) * (b - my.mean)).sum::<f64>() / x.len() as f64;
    cov / (mx.sd * my.sd)
}

/// The statistics of the errors of the links `keep` selects, `errors` being every link's error against
/// ground truth ([`errors_vs_truth`]).
pub fn link_errors(links: &[Link], errors: &[Option<[f64; 3]>], keep: impl Fn(&Link) -> bool) -> LinkErrors {
    let errors: Vec<[f64; 3]> = links.iter().zip(errors).filter(|(l, _)| keep(l)).filter_map(|(_, e)| *e).collect();
    let axis = |k: usize| MeanSd::of(&errors.iter().map(|e| e[k]).collect::<Vec<_>>());
    let n = errors.len();
    let within = LINK_TOLERANCES_M.map(|tol| {
        let ok = errors.iter().filter(|e| e[0].hypot(e[1]) <= tol).count();
        (tol, if n == 0 { 0.0 } else { ok as f64 / n as f64 })
    });
    LinkErrors { n, along_m: axis(0), across_m: axis(1), heading_rad: axis(2), within }
}

#[cfg(test)]
mod tests {
    use super::*;
    use cogmap_core::Stamp;
    use cogmap_pipeline::GroundTruthSample;
    use std::f64::consts::FRAC_PI_2;

    /// A link of `d` metres straight ahead (heading and turn 0), 1 s long.
    fn l(from: u32, to: u32, d: f64, loop_closure: bool) -> Link {
        Link {
            from,
            to,
            d,
            heading_rad: 0.0,
            facing_rad: 0.0,
            delta_time_s: 1.0,
            loop_closure,
            information: [[0.0; 3]; 3],
            rejected: false,
        }
    }

    /// Ground truth along the x axis: the robot at `xs[k]` (m) at `k` s.
    fn truth_on_x(xs: &[f64]) -> GroundTruth {
        let samples: Vec<GroundTruthSample> = (0..)
            .zip(xs)
            .map(|(k, &x)| GroundTruthSample {
                stamp: Stamp::from_secs_f64(f64::from(k)),
                pose: Pose2::new(x, 0.0, 0.0),
            })
            .collect();
        GroundTruth::new(&samples, 2.0)
    }

    /// Experience `id` made at `id` s (its poses do not matter: the errors are measured against the truth).
    fn experience(id: u32) -> Experience {
        Experience { id, stamp: Stamp::from_secs_f64(f64::from(id)), pose: Pose2::default(), created: Pose2::default() }
    }

    #[test]
    fn error_is_taken_in_the_frame_of_the_link_end() {
        // from at the origin facing +y; to 1 m ahead (at (0, 1)), turned to face −x
        let (a, b) = (Pose2::new(0.0, 0.0, FRAC_PI_2), Pose2::new(0.0, 1.0, std::f64::consts::PI));
        // the link says to is 1.02 m ahead and 0.01 m to the right, turned by π/2 + 0.05
        let e = link_error(&Pose2::new(1.02, -0.01, FRAC_PI_2 + 0.05), &a, &b);
        // in to's frame (facing −x in the world, i.e. turned +π/2 from a's frame): the 2 cm ahead of
        // a's frame is to's right (−across), the 1 cm right of a's frame is behind to (−along)
        assert!((e[0] + 0.01).abs() < 1e-12 && (e[1] + 0.02).abs() < 1e-12 && (e[2] - 0.05).abs() < 1e-12, "{e:?}");
    }

    #[test]
    fn statistics_and_tolerances_on_hand_numbers() {
        let gt = truth_on_x(&[0.0, 1.0, 2.0, 3.0]);
        let exps: Vec<Experience> = (0..4).map(experience).collect();
        // true distances 1 m: errors +0.01, −0.03, +0.2 along
        let links = [l(0, 1, 1.01, true), l(1, 2, 0.97, true), l(2, 3, 1.2, true), l(0, 2, 2.0, false)];
        let errors = errors_vs_truth(&links, &exps, &gt);
        let r = link_errors(&links, &errors, |l| l.loop_closure);
        assert_eq!(r.n, 3);
        assert!((r.along_m.mean - 0.06).abs() < 1e-9, "{r:?}");
        let sd = ((0.05f64.powi(2) + 0.09f64.powi(2) + 0.14f64.powi(2)) / 3.0).sqrt();
        assert!((r.along_m.sd - sd).abs() < 1e-9, "{r:?}");
        assert_eq!(r.within, [(0.02, 1.0 / 3.0), (0.05, 2.0 / 3.0), (0.10, 2.0 / 3.0)]);
        assert_eq!(link_errors(&links, &errors, |l| !l.loop_closure).n, 1);
    }

    #[test]
    fn revisit_correlation_on_hand_numbers() {
        // experiences 0 … 5 a metre apart on a line; 6 … 9 revisit it at x = 1 … 4, closing onto 1 … 4
        // with links that say "the matched experience is ahead by" +1, +2, +3, +5 cm (truth: 0)
        let xs: Vec<f64> = (0..10).map(|k| f64::from(k % 6 + k / 6)).collect();
        let gt = truth_on_x(&xs);
        let exps: Vec<Experience> = (0..10).map(experience).collect();
        let mut links: Vec<Link> = (0..5).map(|k| l(k, k + 1, 1.0, false)).collect();
        for (k, err) in [0.01, 0.02, 0.03, 0.05].into_iter().enumerate() {
            links.push(l(6 + k as u32, 1 + k as u32, err, true));
        }
        let r = revisit_correlation(&links, &errors_vs_truth(&links, &exps, &gt));
        assert_eq!(r.pairs, 3);
        // pairs (0.01, 0.02), (0.02, 0.03), (0.03, 0.05)
        let want = pearson(&[0.01, 0.02, 0.03], &[0.02, 0.03, 0.05]);
        assert!((r.along - want).abs() < 1e-9 && want > 0.9, "{r:?} vs {want}");
        assert_eq!((r.across, r.heading), (0.0, 0.0), "constant errors have no correlation");
        assert!((pearson(&[1.0, 2.0, 3.0], &[3.0, 2.0, 1.0]) + 1.0).abs() < 1e-12);
        // a closure after three odometry links starts a new revisit: no new pair
        links.extend([l(9, 10, 1.0, false), l(10, 11, 1.0, false), l(11, 12, 1.0, false), l(12, 4, 0.0, true)]);
        assert_eq!(revisit_correlation(&links, &errors_vs_truth(&links, &exps, &gt)).pairs, 3);
    }

    #[test]
    fn revisit_components_on_hand_numbers() {
        // two revisits of a line 0 … 5: 6, 7 close onto 1, 2 with along errors +1, +3 cm; after three
        // odometry links 10, 11 onto 3, 4 with −1, −3 cm (truth: 0). Within: ±1 cm around each mean, so
        // σ_i² = 4·1e-4 / (4 − 2) = 2e-4; between: means ±2 cm, MS_between = 2·2·4e-4 / 1 = 1.6e-3,
        // n₀ = 2, σ_c² = (1.6e-3 − 2e-4) / 2 = 7e-4
        let gt = truth_on_x(&[0.0, 1.0, 2.0, 3.0, 4.0, 5.0, 1.0, 2.0, 2.5, 2.8, 3.0, 4.0]);
        let exps: Vec<Experience> = (0..12).map(experience).collect();
        let mut links: Vec<Link> = (0..5).map(|k| l(k, k + 1, 1.0, false)).collect();
        links.extend([l(6, 1, 0.01, true), l(7, 2, 0.03, true)]);
        links.extend([l(7, 8, 0.5, false), l(8, 9, 0.3, false), l(9, 10, 0.2, false)]);
        links.extend([l(10, 3, -0.01, true), l(11, 4, -0.03, true)]);
        let r = revisit_components(&links, &errors_vs_truth(&links, &exps, &gt));
        assert_eq!((r.revisits, r.closures), (2, 4), "{r:?}");
        assert!((r.own[0] - 2e-4f64.sqrt()).abs() < 1e-9, "{r:?}");
        assert!((r.common[0] - 7e-4f64.sqrt()).abs() < 1e-9, "{r:?}");
        assert_eq!((r.common[1], r.own[1]), (0.0, 0.0));
    }
}
