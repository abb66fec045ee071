//! Render speed, per part of a camera frame and for whole bags, with min / median / max of repeats.
//!
//! Parts (one thread, ms per frame): the ray caster, the sensor (gain + pixel noise) and the JPEG
//! encoder ([`jpeg`], the `image` crate's, unchanged by the render work: the baseline measured in
//! the same run; the other parts are also given as multiples of it, which the load of a shared
//! machine changes less than milliseconds). Then `simulate` of a 60 s bag on every core: wall and
//! CPU seconds, and what that projects for the 16-minute default bag (17 311 frames; target ≤ 60 s
//! on 2 cores).
//!
//! `cargo bench -p cogmap-sim --bench render`
use cogmap_sim::{apply_sensor, jpeg, render, simulate, Camera, SensorDraw, SimConfig, Trajectory, World};
use image::RgbImage;
use rand::SeedableRng;
use std::time::Instant;

/// User + system CPU seconds of this process so far (Linux `/proc/self/stat`; NaN elsewhere).
fn cpu_seconds() -> f64 {
    let Ok(stat) = std::fs::read_to_string("/proc/self/stat") else { return f64::NAN };
    // Fields after the `(comm)`: state is field 3, utime 14, stime 15 (clock ticks, 100 Hz on Linux).
    let Some(rest) = stat.rsplit(')').next() else { return f64::NAN };
    let f: Vec<f64> = rest.split_whitespace().filter_map(|v| v.parse().ok()).collect();
    match (f.get(10), f.get(11)) {
        (Some(u), Some(s)) => (u + s) / 100.0,
        _ => f64::NAN,
    }
}

/// `min / median / max` of the samples.
fn stats(mut v: Vec<f64>) -> String {
    v.sort_by(f64::total_cmp);
    format!("{:7.3} / {:7.3} / {:7.3}", v[0], v[v.len() / 2], v[v.len() - 1])
}

/// Milliseconds per call of `f` over `n` calls, `reps` times.
fn per_call_ms(reps: usize, n: usize, mut f: impl FnMut(usize)) -> Vec<f64> {
    (0..reps)
        .map(|_| {
            let t0 = Instant::now();
            for k in 0..n {
                f(k);
            }
            t0.elapsed().as_secs_f64() * 1e3 / n as f64
        })
        .collect()
}

fn main() {
    let cfg = SimConfig::default();
    let builds: Vec<f64> = (0..3)
        .map(|_| {
            let t0 = Instant::now();
            std::hint::black_box(World::irat_maze(&cfg.world, cfg.seed));
            t0.elapsed().as_secs_f64()
        })
        .collect();
    let world = World::irat_maze(&cfg.world, cfg.seed);
    let roads = world.roads().expect("default maze has roads");
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
    let traj = Trajectory::generate(roads, &cfg.motion, 120.0, &mut rng);
    let cam = Camera::from(&cfg.camera);
    let (n, reps, q) = (100, 5, cfg.camera.jpeg_quality);
    let poses: Vec<_> = (0..n).map(|k| traj.pose_at(k as f64 * 1.2)).collect();
    let sensor = |k: usize| SensorDraw { gain: 1.0, sigma: 3.0, offset: k as u32 * 7919 };
    let frames: Vec<RgbImage> = poses
        .iter()
        .enumerate()
        .map(|(k, p)| {
            let mut img = render(&world, *p, &cam);
            apply_sensor(&mut img, &sensor(k));
            img
        })
        .collect();
    let r_render = per_call_ms(reps, n, |k| {
        std::hint::black_box(render(&world, poses[k], &cam));
    });
    let mut img = frames[0].clone();
    let r_sensor = per_call_ms(reps, n, |k| apply_sensor(&mut img, &sensor(k)));
    let r_jpeg = per_call_ms(reps, n, |k| {
        std::hint::black_box(jpeg(&frames[k], q).expect("jpeg"));
    });
    let med = |v: &[f64]| {
        let mut v = v.to_vec();
        v.sort_by(f64::total_cmp);
        v[v.len() / 2]
    };
    let base = med(&r_jpeg);
    println!("world build, s:                      {}", stats(builds.clone()));
    println!("ms per frame, 1 thread (min / median / max of {reps} × {n} frames; median ÷ JPEG's):");
    println!("  ray caster                         {}   {:.2} × JPEG", stats(r_render.clone()), med(&r_render) / base);
    println!("  sensor (gain, noise)               {}   {:.2} × JPEG", stats(r_sensor.clone()), med(&r_sensor) / base);
    println!("  JPEG, image crate (baseline)       {}", stats(r_jpeg.clone()));
    println!("  frame total {:.2} ms", med(&r_render) + med(&r_sensor) + base);

    let dir = std::env::temp_dir().join(format!("cogmap-sim-bench-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    let out = dir.join("bench.bag");
    // A 30 s and a 60 s bag: the difference is the cost per frame without the world build.
    let run = |secs: f64| {
        let cfg = SimConfig { duration_s: secs, ..SimConfig::default() };
        let (c0, t0) = (cpu_seconds(), Instant::now());
        let s = simulate(&cfg, &out, |_, _| {}).expect("simulate");
        (t0.elapsed().as_secs_f64(), cpu_seconds() - c0, s.camera_frames as f64)
    };
    let (mut walls, mut cpus, mut per_frame) = (Vec::new(), Vec::new(), Vec::new());
    for _ in 0..3 {
        let (_, cpu30, n30) = run(30.0);
        let (wall, cpu60, n60) = run(60.0);
        walls.push(wall);
        cpus.push(cpu60);
        per_frame.push((cpu60 - cpu30) / (n60 - n30) * 1e3);
    }
    let threads = rayon::current_num_threads();
    println!("simulate ({threads} threads), min / median / max of 3:");
    println!("  60 s bag, wall s                   {}", stats(walls));
    println!("  60 s bag, CPU s                    {}", stats(cpus));
    println!("  CPU per frame (60 s − 30 s bag), ms {}", stats(per_frame.clone()));
    let proj = med(&per_frame) * 17_311.0 / 1e3 + med(&builds);
    println!(
        "  16-minute bag: ≈ {proj:.0} CPU-s, ≈ {:.0} s wall on {threads} idle cores (target ≤ 60 s on 2: {})",
        proj / threads as f64,
        if proj / 2.0 <= 60.0 { "met" } else { "NOT met" }
    );
    let _ = std::fs::remove_dir_all(&dir);
}
