//! The closure checks in whitened units: the arrival χ² test, pairwise consistency against a group of
//! mutually consistent wrong closures, readmission by the estimate, and byte-identical results under load.
mod common;
use cogmap_core::{angle, Pose2};
use cogmap_expmap::consistency::{self, check_closures, CheckParams};
use cogmap_expmap::{g2o, Edge, PoseGraph, Solver, SolverParams};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};

const SIGMA_ODO: f64 = 0.01;
const SIGMA_LC: f64 = 0.005;
const PER_LAP: usize = 100;

fn info(s: f64) -> [[f64; 3]; 3] {
    [[1.0 / (s * s), 0.0, 0.0], [0.0, 1.0 / (s * s), 0.0], [0.0, 0.0, 1.0 / (s * s)]]
}

/// `laps` laps of a circle of 100 poses (odometry σ 1 cm / 0.01 rad, dead-reckoned start), a correct
/// closure to the previous lap every 10 poses (σ 5 mm / 5 mrad), all with their true information.
fn laps(laps: usize, seed: u64) -> (PoseGraph, Vec<Pose2>) {
    laps_with(laps, seed, SIGMA_ODO)
}

/// [`laps`] with odometry noise `sigma_odo`.
fn laps_with(laps: usize, seed: u64, sigma_odo: f64) -> (PoseGraph, Vec<Pose2>) {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let n = laps * PER_LAP;
    let truth: Vec<Pose2> = (0..n)
        .map(|k| {
            let phi = std::f64::consts::TAU * (k % PER_LAP) as f64 / PER_LAP as f64;
            Pose2::new(2.0 * phi.cos(), 2.0 * phi.sin(), angle::wrap_pi(phi + std::f64::consts::FRAC_PI_2))
        })
        .collect();
    let noisy = |d: Pose2, s: f64, rng: &mut ChaCha8Rng| {
        let g = Normal::new(0.0, s).expect("σ > 0");
        Pose2::new(d.x + g.sample(rng), d.y + g.sample(rng), d.theta + g.sample(rng))
    };
    let mut g = PoseGraph { poses: vec![truth[0]], ..Default::default() };
    for k in 1..n {
        let m = noisy(truth[k - 1].between(&truth[k]), sigma_odo, &mut rng);
        let p = g.poses[k - 1].compose(&m);
        g.poses.push(p);
        g.edges.push(Edge { from: k - 1, to: k, delta: m, information: info(sigma_odo), offset: None });
        if k >= PER_LAP && k % 10 == 5 {
            let j = k - PER_LAP;
            let delta = noisy(truth[k].between(&truth[j]), SIGMA_LC, &mut rng);
            g.edges.push(Edge { from: k, to: j, delta, information: info(SIGMA_LC), offset: None });
        }
    }
    (g, truth)
}

/// Closures `k → k − 100 + shift` for `k` in `ks`, measured as "the same place": a wrong claim (the
/// poses are `shift` apart), and all of them the same claim, so they agree with each other.
fn wrong_group(g: &mut PoseGraph, ks: std::ops::Range<usize>, shift: usize) -> Vec<usize> {
    ks.map(|k| {
        g.edges.push(Edge {
            from: k,
            to: k - PER_LAP + shift,
            delta: Pose2::default(),
            information: info(SIGMA_LC),
            offset: None,
        });
        g.edges.len() - 1
    })
    .collect()
}

fn gnc() -> SolverParams {
    SolverParams {
        loss: cogmap_expmap::Loss::Trivial,
        dcs_phi: 5.0,
        max_iterations: 100,
        initial_trust_region_radius: 1e8,
        chord_steps: false,
        ..SolverParams::default()
    }
}

#[test]
fn the_arrival_test_rejects_a_single_gross_closure_and_keeps_the_correct_ones() {
    let (mut g, _) = laps(2, 1);
    // one closure 30 poses (~1.9 m) off what it claims, on a 40-pose loop of ~4 mm odometry drift
    g.edges.push(Edge {
        from: 160,
        to: 120,
        delta: Pose2::new(0.0, 0.0, 0.0),
        information: info(SIGMA_LC),
        offset: None,
    });
    let c = check_closures(&g, &CheckParams { chi2: consistency::CHI2_3_999, pair_chi2: 0.0 });
    let gross = g.edges.len() - 1;
    assert!(c.by_chi2[gross], "the gross closure passes the χ² test");
    let closures: Vec<usize> = (0..g.edges.len()).filter(|&k| c.closure[k]).collect();
    assert_eq!(closures.len(), 11, "10 correct closures and the gross one");
    let wrongly = closures.iter().filter(|&&k| k != gross && c.by_chi2[k]).count();
    assert_eq!(wrongly, 0, "a correct closure fails the χ² test");
}

#[test]
fn pairwise_consistency_rejects_a_group_of_mutually_consistent_wrong_closures() {
    // three laps, 20 correct closures; five consecutive poses of the third lap all claim to be 4 poses
    // (~0.25 m, 0.25 rad) further on the second lap: each alone fits the odometry (σ 3 cm / 0.03 rad a
    // step), together they agree
    let (mut g, truth) = laps_with(3, 2, 0.03);
    let clean = g.clone();
    let wrong = wrong_group(&mut g, 240..245, 4);
    let arrival = check_closures(&g, &CheckParams { chi2: consistency::CHI2_3_999, pair_chi2: 0.0 });
    assert!(wrong.iter().any(|&k| !arrival.by_chi2[k]), "the arrival test alone already rejects them all");
    let c = check_closures(&g, &CheckParams::default());
    for &k in &wrong {
        assert!(c.by_chi2[k] || c.by_pairs[k], "wrong closure {k} kept by the checks");
    }
    let correct_rejected = (0..clean.edges.len()).filter(|&k| c.by_chi2[k] || c.by_pairs[k]).count();
    assert!(correct_rejected <= 1, "{correct_rejected} correct closures rejected");
    // the checked solve is as good as the solve without the wrong group
    let mut checked = g.clone();
    let (r, marks) = Solver::new().solve_checked(&mut checked, &gnc(), &CheckParams::default(), &mut |_| {});
    assert!(r.termination.converged(), "{r:?}");
    let rejected = consistency::rejected(&checked, &gnc(), &marks);
    assert!(wrong.iter().all(|&k| rejected[k]), "a wrong closure is in the final map");
    let mut reference = clean.clone();
    Solver::new().solve_graduated(&mut reference, &gnc(), &mut |_| {});
    let (ate_checked, ate_clean) = (checked.aligned_rmse(&truth), reference.aligned_rmse(&truth));
    assert!(ate_checked <= 1.05 * ate_clean + 1e-4, "checked {ate_checked} vs clean {ate_clean}");
    // the kernel alone lets the group bend the map
    let mut kernel_only = g.clone();
    Solver::new().solve_graduated(&mut kernel_only, &gnc(), &mut |_| {});
    let ate_kernel = kernel_only.aligned_rmse(&truth);
    assert!(ate_kernel > 1.3 * ate_checked, "GNC alone {ate_kernel} vs checked {ate_checked}");
}

#[test]
fn correct_closures_the_pairwise_test_rejects_come_back_by_the_estimate() {
    // five clean laps: the greedy clique leaves out six correct closures (χ² pairs just above the
    // threshold); the solved estimate agrees with each, and the final map has them all
    let (mut g, truth) = laps_with(5, 1, 0.03);
    let mut reference = g.clone();
    let (_, marks) = Solver::new().solve_checked(&mut g, &gnc(), &CheckParams::default(), &mut |_| {});
    let [by_chi2, by_pairs, back, by_estimate] = marks.counts();
    assert!(by_pairs >= 1, "the pairwise test rejects no correct closure: {:?}", marks.counts());
    assert_eq!(back, by_chi2 + by_pairs, "not every correct closure came back: {:?}", marks.counts());
    assert_eq!(by_estimate, 0, "{:?}", marks.counts());
    assert!(consistency::rejected(&g, &gnc(), &marks).iter().all(|&r| !r), "a correct closure is rejected");
    Solver::new().solve_graduated(&mut reference, &gnc(), &mut |_| {});
    let (a, b) = (g.aligned_rmse(&truth), reference.aligned_rmse(&truth));
    assert!((a - b).abs() <= 1e-6, "checked {a} vs unchecked {b}");
}

#[test]
fn the_checked_solve_is_byte_identical_on_an_idle_and_a_loaded_machine() {
    let (mut g, _) = laps(4, 5);
    wrong_group(&mut g, 340..344, 20);
    let solve_to_bytes = || {
        let mut g = g.clone();
        let (r, marks) = Solver::new().solve_checked(&mut g, &gnc(), &CheckParams::default(), &mut |_| {});
        let mut out = Vec::new();
        g2o::write(&g, &mut out).expect("write to memory");
        (out, r.iterations, marks)
    };
    let idle = solve_to_bytes();
    let loaded = common::with_busy_threads(solve_to_bytes);
    assert!(idle.1 > 1, "the solve iterates");
    assert_eq!((idle.1, &idle.2), (loaded.1, &loaded.2));
    assert!(idle.0 == loaded.0, "the g2o output differs between idle and loaded runs");
}
