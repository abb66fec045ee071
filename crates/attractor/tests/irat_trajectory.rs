//! The attractor on the real iRat path: the first 217.6 s of `/overhead/pose` of the iRat 2011
//! Australia run (`../shared/data/irat/overhead_pose_first_218s.csv` beside the checkout, or `$COGMAP_IRAT_POSES`),
//! a 2.7 × 2.1 m road network with several loops driven at ~0.1 m/s. Odometry is derived from the path
//! with the real bag's drift (distance 8 % short, yaw-rate bias 0.01 rad/s ≈ 0.6°/s); views are ideal
//! local view cells keyed by 10 cm cell and 45° sector, 2 % of them recalled at a wrong place. The
//! experience map is the perfect-optimiser stand-in of `common`. Fails when the file is absent.
mod common;

use cogmap_attractor::{Attractor, Params};
use cogmap_core::angle::{signed_delta, wrap_pi};
use cogmap_core::{ActionKind, Odometry, Pose2, Stamp, ViewTemplate};
use common::{coherence, MiniMap};
use std::collections::HashMap;

fn poses() -> Vec<(f64, Pose2)> {
    let path = std::env::var("COGMAP_IRAT_POSES").unwrap_or_else(|_| {
        concat!(env!("CARGO_MANIFEST_DIR"), "/../../../shared/data/irat/overhead_pose_first_218s.csv").to_string()
    });
    // The checkout has ../shared beside it (on CI too): a missing file is a broken setup, not a skip.
    let text = std::fs::read_to_string(&path)
        .unwrap_or_else(|e| panic!("{path}: {e} (the real iRat ground truth is expected in ../shared/data/irat)"));
    let mut out: Vec<(f64, Pose2)> = Vec::new();
    for line in text.lines().skip(1) {
        let f: Vec<f64> = line.split(',').filter_map(|x| x.trim().parse().ok()).collect();
        if let [_, t, x, y, yaw] = f[..] {
            if out.last().is_none_or(|(t0, _)| t > *t0) {
                out.push((t, Pose2::new(x, y, yaw)));
            }
        }
    }
    out
}

struct Outcome {
    templates: usize,
    experiences: usize,
    edges: usize,
    wrong: usize,
    grid: [[f64; 2]; 2],
    hd: [f64; 2],
}

fn run(params: Params, raw: &[(f64, Pose2)], false_per_mille: u64) -> Outcome {
    run_seeded(params, raw, false_per_mille, 0)
}

fn run_seeded(params: Params, raw: &[(f64, Pose2)], false_per_mille: u64, seed: u64) -> Outcome {
    // the map frame: start at (0, 0) with the experience map's initial heading
    let (t0, p0) = raw[0];
    let rot = cogmap_core::OdometryParams::default().exp_initial_em_deg.to_radians() - p0.theta;
    let (s, c) = rot.sin_cos();
    let truth: Vec<(f64, Pose2)> = raw
        .iter()
        .map(|&(t, p)| {
            let (dx, dy) = (p.x - p0.x, p.y - p0.y);
            (t - t0, Pose2::new(c * dx - s * dy, s * dx + c * dy, wrap_pi(p.theta + rot)))
        })
        .collect();
    let mut a = Attractor::new(params.clone(), cogmap_core::OdometryParams::openratslam());
    let mut map =
        MiniMap::new(Pose2::new(0.0, 0.0, cogmap_core::OdometryParams::default().exp_initial_em_deg.to_radians()), 0.0);
    let mut ids: HashMap<(i64, i64, i64), u32> = HashMap::new();
    let mut true_at_exp = Vec::new();
    let (mut edges, mut wrong) = (0, 0);
    let mut rng: u64 = 0x2545_F491_4F6C_DD1D ^ seed.wrapping_mul(0x9E37_79B9_7F4A_7C15);
    let base = 1_322_458_898.0;
    for k in 2..truth.len() - 2 {
        let (t, p) = truth[k];
        // central differences over ±2 samples (the overhead tracker jitters by ~2 mm)
        let (ta, pa) = truth[k - 2];
        let (tb, pb) = truth[k + 2];
        let (dx, dy) = (pb.x - pa.x, pb.y - pa.y);
        let forward = (dy.atan2(dx) - p.theta).cos().signum();
        let v = forward * dx.hypot(dy) / (tb - ta);
        let omega = signed_delta(pa.theta, pb.theta) / (tb - ta);
        let (v_odo, omega_odo) = (0.92 * v, omega + 0.01);
        let stamp = Stamp::from_secs_f64(base + t);
        a.on_odometry(&Odometry::new(stamp, v_odo, omega_odo));
        if k > 2 {
            map.on_odometry(v_odo, omega_odo, t - truth[k - 1].0);
        }
        let key =
            ((p.x / 0.1).floor() as i64, (p.y / 0.1).floor() as i64, (wrap_pi(p.theta) / 0.785).round() as i64 % 8);
        let n = ids.len() as u32;
        let mut id = *ids.entry(key).or_insert(n);
        rng = rng.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        if ids.len() > 20 && (rng >> 33) % 1000 < false_per_mille {
            id = ((rng >> 7) % ids.len() as u64) as u32;
        }
        let Some(act) = a.on_view_template(&ViewTemplate { stamp, id, relative_rad: 0.0 }) else { continue };
        match act.kind {
            ActionKind::CreateNode => true_at_exp.push(p),
            ActionKind::CreateEdge => {
                edges += 1;
                let q: Pose2 = true_at_exp[act.dest_id as usize];
                if (q.x - p.x).hypot(q.y - p.y) > 0.2 {
                    wrong += 1;
                }
            }
            ActionKind::SetNode => {}
        }
        if let Some(correction) = map.on_action(&act, p) {
            a.apply_correction(&correction);
        }
    }
    let k = params.v_scale();
    let exps = a.experiences();
    let grid = [false, true].map(|corrected| {
        [0, 1].map(|axis| {
            let samples = exps.iter().zip(&true_at_exp).map(|(e, q)| {
                let ph = if corrected { e.corrected } else { e.created };
                (ph.grid[axis], if axis == 0 { q.x } else { q.y })
            });
            coherence(samples, k)
        })
    });
    let hd = [false, true].map(|corrected| {
        coherence(
            exps.iter()
                .zip(&true_at_exp)
                .map(|(e, q)| (if corrected { e.corrected.hd } else { e.created.hd }, q.theta)),
            1.0,
        )
    });
    Outcome { templates: ids.len(), experiences: exps.len(), edges, wrong, grid, hd }
}

#[test]
fn real_irat_path_closes_loops_and_becomes_coherent() {
    let raw = poses();
    assert!(raw.len() > 3000);
    for false_per_mille in [0, 20] {
        // OpenRatSLAM's closure (the network set onto the matched experience): this test has no experience map
        // whose corrections would follow the robot (closure_keeps_odometry needs one).
        let o = run(Params::default(), &raw, false_per_mille);
        println!(
            "iRat path, {false_per_mille}‰ false recalls: {} views, {} experiences, {} CREATE_EDGE ({} false); \
             grid {:.3?} → {:.3?} rad, HD {:.3} → {:.3} rad",
            o.templates, o.experiences, o.edges, o.wrong, o.grid[0], o.grid[1], o.hd[0], o.hd[1]
        );
        assert!(o.edges > 100, "{}", o.edges);
        assert!(o.wrong * 50 <= o.edges, "{} of {}", o.wrong, o.edges);
        if false_per_mille == 0 {
            // ideal views: the corrected phases are about twice (x) to five times (y) more coherent
            assert!((0..2).all(|axis| o.grid[1][axis] < 0.6 * o.grid[0][axis]), "{:?}", o.grid);
            assert!(o.hd[1] < 0.4 * o.hd[0], "{:?}", o.hd);
        } else {
            // with false recalls the gain is smaller (see the report), but the phases stay usable
            assert!((0..2).all(|axis| o.grid[1][axis] < 1.6), "{:?}", o.grid);
            assert!(o.hd[1] < 0.7, "{:?}", o.hd);
        }
    }
}

#[test]
#[ignore = "a parameter sweep for the report: cargo test -p cogmap-attractor --test irat_trajectory -- --ignored --nocapture"]
fn sweep_on_the_irat_path() {
    let raw = poses();
    let d = Params::default();
    let variants: Vec<(&str, Params)> = vec![
        ("default", d.clone()),
        ("no snap", Params { recalibrate_on_closure: false, ..d.clone() }),
        ("delta_cali 0.5", Params { delta_cali: 0.5, ..d.clone() }),
        ("delta_cali 0.9", Params { delta_cali: 0.9, ..d.clone() }),
        ("inject 200", Params { inject_weight: 200.0, ..d.clone() }),
        ("inject 400", Params { inject_weight: 400.0, ..d.clone() }),
        ("inject 50", Params { inject_weight: 50.0, ..d.clone() }),
        ("thr 0.3", Params { familiarity_threshold_rad: 0.3, ..d.clone() }),
        ("not joint", Params { familiarity_joint: false, ..d.clone() }),
        (
            "paper literal 400",
            Params { inject_weight: 400.0, familiarity_joint: false, familiar_absorbs_calibration: false, ..d.clone() },
        ),
    ];
    for (name, p) in variants {
        for f in [0, 20] {
            let o = run(p.clone(), &raw, f);
            println!(
                "{name:18} {f:2}‰: {} exps, {} edges ({} false); grid {:.3?} → {:.3?}, HD {:.3} → {:.3}",
                o.experiences, o.edges, o.wrong, o.grid[0], o.grid[1], o.hd[0], o.hd[1]
            );
        }
    }
}
