//! The synthetic laps graph both benchmarks solve: noisy laps of a circular track (100 poses a lap,
//! ~0.1 m apart, lap radius varying by ±5 cm), odometry links with σ = 1 cm / 0.01 rad, ~8 % of the
//! poses with a loop-closure link to the previous lap (σ = 5 mm / 5 mrad), and `wrong` gross wrong
//! closures ("same place" to a random earlier pose).
use cogmap_core::{angle, Pose2};
use cogmap_expmap::{Edge, PoseGraph};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};

/// Poses a lap.
pub const PER_LAP: usize = 100;

/// Odometry and loop-closure noise (σ of x, y and θ).
pub const SIGMA_ODOMETRY: f64 = 0.01;
pub const SIGMA_CLOSURE: f64 = 0.005;

/// A generated graph and what it was made from.
pub struct Laps {
    pub truth: Vec<Pose2>,
    /// Dead-reckoned poses (the start of a solve), every link.
    pub graph: PoseGraph,
    /// Per loop-closure edge (index into `graph.edges`): whether it is right.
    pub closures: Vec<(usize, bool)>,
}

/// `n` poses from `seed`, with `n_wrong` wrong closures; `information(σ)` is the information matrix
/// of a link of noise `σ`.
pub fn laps(n: usize, seed: u64, n_wrong: usize, information: impl Fn(f64) -> [[f64; 3]; 3]) -> Laps {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let noise = |s: f64| Normal::new(0.0, s).expect("σ > 0");
    let (n_odo, n_lc) = (noise(SIGMA_ODOMETRY), noise(SIGMA_CLOSURE));
    let truth: Vec<Pose2> = (0..n)
        .map(|k| {
            let lap = (k / PER_LAP) as f64;
            let phi = std::f64::consts::TAU * (k % PER_LAP) as f64 / PER_LAP as f64;
            let r = 1.6 + 0.05 * (1.3 * lap).sin();
            Pose2::new(r * phi.cos(), r * phi.sin(), angle::wrap_pi(phi + std::f64::consts::FRAC_PI_2))
        })
        .collect();
    let noisy = |t: Pose2, d: &Normal<f64>, rng: &mut ChaCha8Rng| {
        Pose2::new(t.x + d.sample(rng), t.y + d.sample(rng), t.theta + d.sample(rng))
    };
    let mut poses = vec![truth[0]];
    let (mut edges, mut closures) = (Vec::new(), Vec::new());
    let p_closure = 0.08 * n as f64 / (n - PER_LAP) as f64;
    let wrong_at: Vec<usize> = (0..n_wrong).map(|_| rng.gen_range(PER_LAP..n)).collect();
    for k in 1..n {
        let m = noisy(truth[k - 1].between(&truth[k]), &n_odo, &mut rng);
        poses.push(poses[k - 1].compose(&m));
        edges.push(Edge { from: k - 1, to: k, delta: m, information: information(SIGMA_ODOMETRY), offset: None });
        if k >= PER_LAP && rng.gen_bool(p_closure.min(1.0)) {
            let j = k - PER_LAP;
            let delta = noisy(truth[k].between(&truth[j]), &n_lc, &mut rng);
            closures.push((edges.len(), true));
            edges.push(Edge { from: k, to: j, delta, information: information(SIGMA_CLOSURE), offset: None });
        }
        for _ in wrong_at.iter().filter(|&&w| w == k) {
            let j = rng.gen_range(0..k - PER_LAP / 2);
            closures.push((edges.len(), false));
            edges.push(Edge {
                from: k,
                to: j,
                delta: Pose2::default(),
                information: information(SIGMA_CLOSURE),
                offset: None,
            });
        }
    }
    Laps { truth, graph: PoseGraph { poses, edges, ..Default::default() }, closures }
}
