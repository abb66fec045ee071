//! Variance-component estimation on a graph whose link errors are independent, with known σ.
use cogmap_core::{angle, Pose2};
use cogmap_expmap::noise::{components, reference_variances, NoiseModel, PROBES};
use cogmap_expmap::{solve, Edge, Params, PoseGraph};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};
use std::f64::consts::{FRAC_PI_2, TAU};

/// Noise σ of the test graph: odometry along, across, heading; closure position, heading.
const SIGMA: [f64; 5] = [0.001, 0.002, 0.001, 0.01, 0.02];

/// Four laps of a circle of radius 3 m, 150 experiences a lap (12.6 cm apart), odometry links with
/// independent Gaussian errors along / across the displacement and in heading, and from the second lap on
/// a loop closure to the first lap from every third experience, with position and heading errors. The
/// information is the default parameters' constants, so that the estimate must find `SIGMA`.
fn graph(params: &Params, seed: u64) -> (PoseGraph, Vec<f64>, Vec<bool>) {
    let (per_lap, n) = (150, 600);
    let truth: Vec<Pose2> = (0..n)
        .map(|k| {
            let phi = TAU * k as f64 / per_lap as f64;
            Pose2::new(3.0 * phi.cos(), 3.0 * phi.sin(), angle::wrap_pi(phi + FRAC_PI_2))
        })
        .collect();
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut noise = |s: f64| Normal::new(0.0, s).expect("σ > 0").sample(&mut rng);
    let (odometry, closure) = (params.information(), params.closure_information());
    let (mut edges, mut axes, mut flags) = (Vec::new(), Vec::new(), Vec::new());
    let mut poses = vec![truth[0]];
    for k in 1..n {
        let mut d = truth[k - 1].between(&truth[k]);
        let h = d.y.atan2(d.x);
        let (along, across) = (noise(SIGMA[0]), noise(SIGMA[1]));
        d.x += along * h.cos() - across * h.sin();
        d.y += along * h.sin() + across * h.cos();
        d.theta += noise(SIGMA[2]);
        poses.push(poses[k - 1].compose(&d));
        edges.push(Edge { from: k - 1, to: k, delta: d, information: odometry, offset: None });
        axes.push(h);
        flags.push(false);
        if k >= per_lap && k % 3 == 0 {
            let j = k % per_lap;
            let mut d = truth[k].between(&truth[j]);
            d.x += noise(SIGMA[3]);
            d.y += noise(SIGMA[3]);
            d.theta += noise(SIGMA[4]);
            edges.push(Edge { from: k, to: j, delta: d, information: closure, offset: None });
            axes.push(d.y.atan2(d.x));
            flags.push(true);
        }
    }
    (PoseGraph { poses, edges, ..Default::default() }, axes, flags)
}

/// Iterates estimate → re-weight → solve from the constants (with `prior_dof` pseudo-observations at the
/// constants) until no factor moves by 0.1 %; the σ per group, the constants, and the last relative change.
fn estimate(seed: u64, prior_dof: f64) -> ([f64; 5], [f64; 5], f64) {
    let params = Params::default();
    let (mut g, axes, flags) = graph(&params, seed);
    let prior: Vec<[[f64; 3]; 3]> = g.edges.iter().map(|e| e.information).collect();
    let solver = params.solver();
    let reference = reference_variances(&params);
    let mut model = NoiseModel::default();
    let mut change = f64::INFINITY;
    for _ in 0..40 {
        solve(&mut g, &solver);
        let c = components(&g, &axes, &flags, (solver.loss, solver.dcs_phi), PROBES).expect("factors");
        // the redundancies add up to rows − unknowns (Hutchinson: within its standard error)
        let total: f64 = c.redundancy.iter().sum();
        let rows = 3.0 * g.edges.len() as f64 - 3.0 * (g.poses.len() - 1) as f64;
        assert!((total - rows).abs() < 0.05 * rows, "{total} vs {rows}");
        change = model.update(&c, &reference, prior_dof);
        for ((e, o), (&axis, &closure)) in g.edges.iter_mut().zip(&prior).zip(axes.iter().zip(&flags)) {
            e.information = model.scale(o, axis, closure);
        }
        if change < 1e-3 {
            break;
        }
    }
    let constants = [
        params.link_sigma_xy_m,
        params.link_sigma_xy_m,
        params.link_sigma_theta_rad,
        params.closure_sigma_along_m,
        params.closure_sigma_theta_rad,
    ];
    let mut sigma = [0.0; 5];
    for (s, (f, c)) in sigma.iter_mut().zip(model.factors.iter().zip(constants)) {
        *s = f.sqrt() * c;
    }
    (sigma, constants, change)
}

#[test]
fn the_estimate_recovers_the_closure_noise_and_not_the_odometry_s() {
    // from the constants (odometry 2 mm / 8 mrad, closures 17 mm / 50 mrad), without a prior, to the
    // closures' 10 mm and 20 mrad within 10 % on three draws of the noise. The odometry groups have little
    // redundancy (≈ 15, 35 and 25 of 599 rows: a spanning tree's links are mostly determined by
    // themselves) and their estimates trade against each other: between draws they scatter by factors of
    // 2–5 and are only checked to be positive and below 3× the truth.
    for seed in [7, 8, 10] {
        let (sigma, _, change) = estimate(seed, 0.0);
        println!("seed {seed}: σ {sigma:?} (true {SIGMA:?}), last change {change:.1e}");
        assert!(change < 1e-2, "seed {seed} converges: {change}");
        for g in [3, 4] {
            assert!((sigma[g] / SIGMA[g] - 1.0).abs() < 0.1, "seed {seed}, group {g}: σ {} vs {}", sigma[g], SIGMA[g]);
        }
        for g in 0..3 {
            assert!(sigma[g] > 0.0 && sigma[g] < 3.0 * SIGMA[g], "seed {seed}, group {g}: σ {}", sigma[g]);
        }
    }
}

#[test]
fn without_the_prior_a_group_can_collapse_and_the_prior_holds_it() {
    // seed 9: without the prior the odometry's along σ heads for 0 (the iteration's degenerate fixed
    // point: a group whose weight grows loses its redundancy); ν₀ = 10 keeps it between truth and constant
    let (free, _, _) = estimate(9, 0.0);
    let (held, constants, change) = estimate(9, Params::default().noise_prior_dof);
    println!("seed 9 along: {:.5} m without the prior, {:.5} m with it; σ {held:?}", free[0], held[0]);
    assert!(free[0] < 0.3 * SIGMA[0], "{free:?}");
    assert!(held[0] > 0.7 * SIGMA[0] && held[0] < 1.3 * constants[0] && change < 1e-2, "{held:?} {change}");
}

#[test]
fn the_prior_holds_a_group_without_redundancy_and_the_factors_scale_in_the_axis_frame() {
    let params = Params::default();
    let reference = reference_variances(&params);
    let mut model = NoiseModel::default();
    // a group with r = 0 and Σ w e² = 0 keeps f = 1; one with r = 90, Σ w e²/s = 9 and ν₀ = 10 goes to 0.19
    let c = cogmap_expmap::noise::Components {
        quadratic: [9.0 * reference[0], 0.0, 0.0, 0.0, 0.0],
        redundancy: [90.0, 0.0, 0.0, 0.0, 0.0],
        rows: [100.0; 5],
    };
    model.update(&c, &reference, 10.0);
    assert!((model.factors[0] - 0.19).abs() < 1e-12 && model.factors[1..] == [1.0; 4], "{:?}", model.factors);
    // along a displacement at 90°: the along factor scales the from-frame's y
    let m = NoiseModel { factors: [4.0, 1.0, 0.25, 1.0, 1.0], closures: 0 };
    let o = m.scale(&params.information(), FRAC_PI_2, false);
    assert!((o[0][0] - 1.0).abs() < 1e-12 && (o[1][1] - 0.25).abs() < 1e-12 && o[0][1].abs() < 1e-12, "{o:?}");
    assert!((o[2][2] - 40.0).abs() < 1e-9, "{o:?}");
}
