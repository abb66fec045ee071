//! Integration tests of `cogmap_sim`: determinism of the bag, odometry drift against its
//! configuration, and whether views identify places (the OpenRatSLAM template metric).
use cogmap_bag::BagReader;
use cogmap_core::{angle, Pose2};
use cogmap_msgs::{geometry_msgs, nav_msgs, sensor_msgs};
use cogmap_sim::{
    apply_sensor, integrate_arc, odometry_samples, render, scene, simulate, Camera, OdometryNoise, Preset, SensorDraw,
    SimConfig, SimError, CAMERA_TOPIC, JPEG_FORMAT, ODOM_TOPIC, POSE_TOPIC,
};
use image::RgbImage;
use std::path::PathBuf;

fn short(seed: u64, duration: f64) -> SimConfig {
    SimConfig { seed, duration_s: duration, ..SimConfig::default() }
}

/// Frames render on every core of rayon's pool while the batch before is written: the bag must not depend on
/// the number of threads. 8 s = 161 ticks = three batches, with the overhead camera.
#[test]
fn one_thread_and_many_give_identical_bytes() {
    let dir = tempfile::tempdir().unwrap();
    let cfg = SimConfig { overhead_image: true, ..short(3, 8.0) };
    let mut bags = Vec::new();
    for threads in [1, 3] {
        let path = dir.path().join(format!("t{threads}.bag"));
        let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
        let mut calls = Vec::new();
        pool.install(|| simulate(&cfg, &path, |done, total| calls.push((done, total)))).unwrap();
        assert_eq!(calls.first().map(|c| c.0), Some(0));
        assert!(calls.windows(2).all(|w| w[0].0 <= w[1].0) && calls.last().is_some_and(|c| c.0 == c.1), "{calls:?}");
        bags.push((std::fs::read(&path).unwrap(), std::fs::read(cogmap_sim::ground_truth_path(&path)).unwrap()));
    }
    assert!(bags[0].0.len() > 100_000);
    assert!(bags[0] == bags[1], "1 thread and 3 threads give different bags");
}

/// FNV-1a, 64 bit: a fixed hash of a file's bytes.
fn fnv1a(bytes: &[u8]) -> u64 {
    bytes.iter().fold(0xcbf2_9ce4_8422_2325, |h, &b| (h ^ u64::from(b)).wrapping_mul(0x100_0000_01b3))
}

/// The renderer's speed-ups (exact floor/round, table decoding, column-major textures) keep every byte: the
/// hashes are those of the bags made by the renderer before them (commit bacc839, on which every README
/// figure was measured; its 120 s and 960 s default bags have the same sha256 as this version's).
#[test]
fn bags_keep_the_bytes_of_the_renderer_the_figures_were_measured_with() {
    let dir = tempfile::tempdir().unwrap();
    let cases = [
        (short(1, 8.0), (3_036_388, 0x3426_d63a_d7c4_3a1d), (7_069, 0x74f6_4c32_427d_9ec4)),
        (
            SimConfig { overhead_image: true, ..short(3, 8.0) },
            (3_353_367, 0xc927_3ad3_3f98_9411),
            (6_971, 0xd18e_86fa_b5cf_fbd4),
        ),
    ];
    for (k, (cfg, bag, gt)) in cases.iter().enumerate() {
        let path = dir.path().join(format!("h{k}.bag"));
        simulate(cfg, &path, |_, _| {}).unwrap();
        let b = std::fs::read(&path).unwrap();
        let g = std::fs::read(cogmap_sim::ground_truth_path(&path)).unwrap();
        assert_eq!((b.len(), fnv1a(&b)), *bag, "bag of case {k} (seed {})", cfg.seed);
        assert_eq!((g.len(), fnv1a(&g)), *gt, "ground truth of case {k}");
    }
}

#[test]
fn same_seed_gives_identical_bytes() {
    let dir = tempfile::tempdir().unwrap();
    let (a, b, c) = (dir.path().join("a.bag"), dir.path().join("b.bag"), dir.path().join("c.bag"));
    let sa = simulate(&short(7, 5.0), &a, |_, _| {}).unwrap();
    simulate(&short(7, 5.0), &b, |_, _| {}).unwrap();
    simulate(&short(8, 5.0), &c, |_, _| {}).unwrap();
    let (ba, bb, bc) = (std::fs::read(&a).unwrap(), std::fs::read(&b).unwrap(), std::fs::read(&c).unwrap());
    assert!(ba == bb, "same seed, different bags");
    assert!(ba != bc, "different seeds, same bag");
    assert_eq!(std::fs::read(&sa.ground_truth_csv).unwrap(), std::fs::read(cogmap_sim::ground_truth_path(&b)).unwrap());
    // 5 s at 20 Hz: 101 ticks, ~10 % of the frames dropped.
    assert_eq!(sa.odometry_messages, 101);
    assert!((80..=100).contains(&sa.camera_frames), "{}", sa.camera_frames);
    assert_eq!(sa.pose_messages, sa.camera_frames);

    // The bag reads back: topics, JPEG format and size, receive time = header stamp, start epoch.
    let bag = BagReader::open(&a).unwrap();
    let mut counts = [0usize; 3];
    for m in bag.messages(&[CAMERA_TOPIC, ODOM_TOPIC, POSE_TOPIC]) {
        let m = m.unwrap();
        match &*m.topic {
            CAMERA_TOPIC => {
                let img: sensor_msgs::CompressedImage = m.decode().unwrap();
                assert_eq!(img.format, JPEG_FORMAT);
                assert_eq!(cogmap_msgs::convert::stamp_from_ros(img.header.stamp), m.time);
                let dec = image::load_from_memory(&img.data).unwrap();
                assert_eq!((dec.width(), dec.height()), (416, 240));
                counts[0] += 1;
            }
            ODOM_TOPIC => {
                let o: nav_msgs::Odometry = m.decode().unwrap();
                assert_eq!((o.header.frame_id.as_str(), o.child_frame_id.as_str()), ("odom", "base_link"));
                assert_eq!(cogmap_msgs::convert::stamp_from_ros(o.header.stamp), m.time);
                counts[1] += 1;
            }
            _ => {
                let p: geometry_msgs::PoseStamped = m.decode().unwrap();
                assert_eq!(p.header.frame_id, "");
                assert!(m.time.secs_f64() >= 1_322_458_898.0 && m.time.secs_f64() < 1_322_458_904.0);
                counts[2] += 1;
            }
        }
    }
    assert_eq!(counts, [sa.camera_frames, 101, sa.pose_messages]);
}

#[test]
fn ideal_odometry_reproduces_ground_truth() {
    let cfg = SimConfig { duration_s: 300.0, odometry: OdometryNoise::preset(Preset::Ideal), ..SimConfig::default() };
    let (_, traj) = scene(&cfg).unwrap();
    let (samples, _) = odometry_samples(&cfg, &traj);
    let p0 = traj.pose_at(samples[0].t);
    let mut worst: f64 = 0.0;
    for s in &samples {
        // The odom frame starts at the origin: map it onto the start pose.
        let (c, si) = (p0.theta.cos(), p0.theta.sin());
        let x = p0.x + c * s.pose.x - si * s.pose.y;
        let y = p0.y + si * s.pose.x + c * s.pose.y;
        let g = traj.pose_at(s.t);
        worst = worst.max((x - g.x).hypot(y - g.y));
        assert!(angle::signed_delta(p0.theta + s.pose.theta, g.theta).abs() < 1e-6);
    }
    assert!(worst < 0.001, "ideal odometry is {worst} m off the ground truth after 300 s");
    assert!(traj.length_until(300.0) > 25.0);
}

#[test]
fn irat_drift_matches_its_configuration() {
    let cfg = SimConfig { duration_s: 900.0, ..SimConfig::default() };
    let n = cfg.odometry;
    let (_, traj) = scene(&cfg).unwrap();
    let (samples, model) = odometry_samples(&cfg, &traj);
    let within = |got: f64, want: f64, what: &str| {
        assert!((got - want).abs() <= 0.2 * want.abs(), "{what}: measured {got}, configured {want}");
        eprintln!("{what}: measured {got:.5}, configured {want:.5}");
    };
    let moving: Vec<_> = samples.iter().filter(|s| s.dt > 0.0).collect();
    let dist_odo: f64 = moving.iter().map(|s| s.v * s.dt).sum();
    let dist_true: f64 = moving.iter().map(|s| s.v_true * s.dt).sum();
    within(dist_odo / dist_true, n.k_v, "distance scale k_v");
    let rel: Vec<f64> = moving.iter().filter(|s| s.v_true > 0.03).map(|s| s.v / (n.k_v * s.v_true) - 1.0).collect();
    within(std(&rel), n.sigma_v, "speed noise σ_v");
    // Heading bias: ω_odo − k_ω ω is b_ω(t) + ε_ω; its mean over the first 60 s is ≈ b_ω0.
    let res: Vec<f64> = moving.iter().map(|s| s.omega - model.k_omega() * s.omega_true).collect();
    let first: Vec<f64> = moving.iter().zip(&res).filter(|(s, _)| s.t < 60.0).map(|(_, r)| *r).collect();
    let bias0 = first.iter().sum::<f64>() / first.len() as f64;
    assert!((bias0 - n.b_omega).abs() < 0.004, "initial bias {bias0}, configured {}", n.b_omega);
    eprintln!("heading bias over the first 60 s: {bias0:.5} rad/s (configured {})", n.b_omega);
    let white: Vec<f64> = moving.iter().zip(&res).map(|(s, r)| r - s.bias).collect();
    within(std(&white), n.sigma_omega, "yaw-rate noise σ_ω");
    let incr: Vec<f64> = moving.windows(2).map(|w| (w[1].bias - w[0].bias) / w[1].dt.sqrt()).collect();
    within(std(&incr), n.b_omega_walk, "bias random walk σ_b");
    // Across runs the drawn k_ω spreads by σ_kω.
    let ks: Vec<f64> = (0..300u64)
        .map(|seed| {
            let c = SimConfig { seed, duration_s: 1.0, ..SimConfig::default() };
            odometry_samples(&c, &traj).1.k_omega()
        })
        .collect();
    within(std(&ks), n.k_omega_sigma, "k_ω spread across runs");
    // Heading drift of the integrated odometry, rad/s, is of the order of the bias.
    let last = samples.last().unwrap();
    let true_turn = angle::signed_delta(traj.pose_at(0.0).theta, traj.pose_at(last.t).theta);
    eprintln!(
        "odometry heading error after {:.0} s: {:.1}°",
        last.t,
        angle::signed_delta(true_turn, last.pose.theta).to_degrees()
    );
}

fn std(v: &[f64]) -> f64 {
    let m = v.iter().sum::<f64>() / v.len() as f64;
    (v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (v.len() - 1) as f64).sqrt()
}

/// OpenRatSLAM's template: 60 × 20 block means of (B+G+R)/3/255 over rows 0–139, cols 0–359.
fn template(img: &RgbImage) -> Vec<f64> {
    let mut t = vec![0.0; 60 * 20];
    for by in 0..20 {
        for bx in 0..60 {
            let mut s = 0.0;
            for y in by * 7..by * 7 + 7 {
                for x in bx * 6..bx * 6 + 6 {
                    let p = img.get_pixel(x as u32, y as u32);
                    s += (f64::from(p[0]) + f64::from(p[1]) + f64::from(p[2])) / 3.0 / 255.0;
                }
            }
            t[by * 60 + bx] = s / 42.0;
        }
    }
    t
}

/// OpenRatSLAM's `compare`: the least mean |a − b| over column shifts of ±4 blocks.
fn template_error(a: &[f64], b: &[f64]) -> f64 {
    (-4i32..=4)
        .map(|sh| {
            let (mut s, mut n) = (0.0, 0);
            for y in 0..20 {
                for x in 0..60i32 {
                    let xs = x + sh;
                    if (0..60).contains(&xs) {
                        s += (a[y * 60 + x as usize] - b[y * 60 + xs as usize]).abs();
                        n += 1;
                    }
                }
            }
            s / f64::from(n)
        })
        .fold(f64::INFINITY, f64::min)
}

fn mad(a: &RgbImage, b: &RgbImage) -> f64 {
    a.as_raw().iter().zip(b.as_raw()).map(|(x, y)| f64::from(x.abs_diff(*y))).sum::<f64>() / a.as_raw().len() as f64
}

#[test]
fn views_identify_places() {
    let cfg = SimConfig { duration_s: 400.0, ..SimConfig::default() };
    let (world, traj) = scene(&cfg).unwrap();
    let cam = Camera::from(&cfg.camera);
    let shot = |p: Pose2, k: u32| {
        let mut img = render(&world, p, &cam);
        apply_sensor(
            &mut img,
            &SensorDraw { gain: 1.0 + 0.01 * (k % 5) as f32 - 0.02, sigma: 3.0, offset: k * 104_729 },
        );
        img
    };
    // Revisits: a pose on the first lap and one ≥ 60 s later within 2 cm and 5°.
    let mut revisits = Vec::new();
    let mut t = 5.0;
    while t < 150.0 && revisits.len() < 8 {
        let p = traj.pose_at(t);
        let mut u = t + 60.0;
        while u < traj.duration() {
            let q = traj.pose_at(u);
            if (p.x - q.x).hypot(p.y - q.y) < 0.02 && angle::signed_delta(p.theta, q.theta).abs() < 5f64.to_radians() {
                revisits.push((t, u));
                break;
            }
            u += 0.05;
        }
        t += 9.0;
    }
    assert!(revisits.len() >= 5, "only {} revisits found", revisits.len());
    let (mut same_mad, mut far_mad, mut same_vt, mut far_vt) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
    for (k, &(t1, t2)) in revisits.iter().enumerate() {
        let p = traj.pose_at(t1);
        // 0.3 m further along the path on the same lap.
        let mut tf = t1;
        while (traj.pose_at(tf).x - p.x).hypot(traj.pose_at(tf).y - p.y) < 0.3 {
            tf += 0.05;
        }
        let (a, b, c) =
            (shot(p, 3 * k as u32), shot(traj.pose_at(t2), 3 * k as u32 + 1), shot(traj.pose_at(tf), 3 * k as u32 + 2));
        same_mad.push(mad(&a, &b));
        far_mad.push(mad(&a, &c));
        // Template metric with small deliberate offsets (1–2 cm sideways/forward, 2°).
        let off = Pose2::new(
            p.x + 0.015 * (p.theta + 1.2).cos(),
            p.y + 0.015 * (p.theta + 1.2).sin(),
            p.theta + 2f64.to_radians(),
        );
        let (ta, to, tc) = (template(&a), template(&shot(off, 1000 + k as u32)), template(&c));
        same_vt.push(template_error(&ta, &to));
        far_vt.push(template_error(&ta, &tc));
    }
    let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len() as f64;
    eprintln!(
        "revisits {}: MAD same place {:.2} vs 0.3 m apart {:.2} (8-bit levels); template error same place (1.5 cm, 2°) {:.4} vs 0.3 m {:.4}",
        revisits.len(),
        mean(&same_mad),
        mean(&far_mad),
        mean(&same_vt),
        mean(&far_vt)
    );
    eprintln!("  same-place template errors {same_vt:.4?}\n  0.3 m template errors {far_vt:.4?}");
    assert!(mean(&same_mad) < mean(&far_mad), "revisit views are not closer than views 0.3 m apart");
    let wins = same_mad.iter().zip(&far_mad).filter(|(s, f)| s < f).count();
    assert!(wins * 4 >= revisits.len() * 3, "only {wins}/{} revisits closer than 0.3 m", revisits.len());
    assert!(mean(&same_vt) < 0.03, "template error at the same place {}", mean(&same_vt));
    assert!(mean(&far_vt) > 1.5 * mean(&same_vt), "places 0.3 m apart are not distinguishable");
}

#[test]
fn bad_options_give_clear_errors() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("x.bag");
    let run = |c: SimConfig| simulate(&c, &out, |_, _| {}).unwrap_err().to_string();
    assert!(run(short(1, -3.0)).contains("--duration"));
    assert!(run(short(1, 0.0)).contains("--duration"));
    let mut c = short(1, 5.0);
    c.camera.hfov_deg = 0.0;
    assert!(run(c).contains("--hfov"));
    let missing = PathBuf::from("/nonexistent/path.csv");
    let e = run(SimConfig { trajectory: Some(missing), ..short(1, 5.0) });
    assert!(e.contains("/nonexistent/path.csv"), "{e}");
    let csv = dir.path().join("t.csv");
    std::fs::write(&csv, "bag_t,stamp,x,y,yaw\n0,0,0,0,0\n0,0.05,0.005,0,0\n").unwrap();
    let e = run(SimConfig { trajectory: Some(csv.clone()), ..short(1, 5.0) });
    assert!(e.contains("t.csv") && e.contains("too short"), "{e}");
    let mut text = String::from("bag_t,stamp,x,y,yaw\n");
    for k in 0..100 {
        let x = if k == 50 { 3.0 } else { k as f64 * 0.005 };
        text.push_str(&format!("0,{},{x},0,0\n", k as f64 * 0.05));
    }
    std::fs::write(&csv, text).unwrap();
    let e = simulate(&SimConfig { trajectory: Some(csv.clone()), ..short(1, 5.0) }, &out, |_, _| {}).unwrap_err();
    assert!(matches!(e, SimError::TrajectoryUnusable { .. }), "{e}");
    assert!(e.to_string().contains("line 52") && e.to_string().contains("leave"), "{e}");
    std::fs::write(&csv, "stamp,x,y\n0,0,0\n").unwrap();
    let e = run(SimConfig { trajectory: Some(csv), ..short(1, 5.0) });
    assert!(e.contains("yaw"), "{e}");
}

/// The real iRat ground truth (first 218 s), if this checkout has `shared/` beside it.
fn real_path() -> Option<PathBuf> {
    let here = PathBuf::from(env!("CARGO_MANIFEST_DIR"));
    [
        here.join("../../../shared/data/irat/overhead_pose_first_218s.csv"),
        PathBuf::from("/work/shared/data/irat/overhead_pose_first_218s.csv"),
    ]
    .into_iter()
    .find(|p| p.exists())
}

#[test]
fn drives_the_real_irat_path() {
    // The checkout has ../shared beside it (on CI too): a missing file is a broken setup, not a skip.
    let csv = real_path().expect("the real iRat ground truth is expected in ../shared/data/irat");
    let cfg = SimConfig { trajectory: Some(csv), duration_s: 86_400.0, ..SimConfig::default() };
    let (world, traj) = scene(&cfg).unwrap();
    assert!((217.0..218.0).contains(&traj.duration()), "{}", traj.duration());
    let len = traj.length();
    assert!((20.0..24.0).contains(&len), "{len}");
    assert!(world.billboards().len() >= 8);
    // Start pose of the real run: (2.53, −0.17), heading ≈ 47°.
    let p = traj.pose_at(0.0);
    assert!((p.x - 2.53).abs() < 0.01 && (p.y + 0.17).abs() < 0.01, "{p:?}");
    let end = integrate_arc(p, 0.0, 0.0, 1.0);
    assert_eq!(end, p);
}
