//! Render speed: frames/s of the ray caster alone, with sensor noise + JPEG, and seconds of bag per
//! wall second for a 60 s bag (target: a 16-minute bag in under 2 minutes on 2 cores, i.e. ≥ 8 s/s).
//!
//! `cargo bench -p cogmap-sim --bench render`
use cogmap_sim::{apply_sensor, jpeg, render, simulate, Camera, SensorDraw, SimConfig, Trajectory, World};
use rand::SeedableRng;
use std::time::Instant;

fn main() {
    let cfg = SimConfig::default();
    let t0 = Instant::now();
    let world = World::irat_maze(&cfg.world, cfg.seed);
    let build = t0.elapsed().as_secs_f64();
    let roads = world.roads().expect("default maze has roads");
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
    let traj = Trajectory::generate(roads, &cfg.motion, 120.0, &mut rng);
    let cam = Camera::from(&cfg.camera);
    let n = 300;
    let poses: Vec<_> = (0..n).map(|k| traj.pose_at(k as f64 * 0.4)).collect();
    let t0 = Instant::now();
    let mut checksum = 0u64;
    for p in &poses {
        checksum += u64::from(render(&world, *p, &cam).as_raw()[5000]);
    }
    let render_fps = n as f64 / t0.elapsed().as_secs_f64();
    let t0 = Instant::now();
    let mut bytes = 0usize;
    for (k, p) in poses.iter().enumerate() {
        let mut img = render(&world, *p, &cam);
        apply_sensor(&mut img, &SensorDraw { gain: 1.0, sigma: 3.0, offset: k as u32 * 7919 });
        bytes += jpeg(&img, cfg.camera.jpeg_quality).expect("jpeg").len();
    }
    let full_fps = n as f64 / t0.elapsed().as_secs_f64();
    let img0 = render(&world, poses[0], &cam);
    let t0 = Instant::now();
    for k in 0..n {
        let mut img = img0.clone();
        apply_sensor(&mut img, &SensorDraw { gain: 1.0, sigma: 3.0, offset: k as u32 * 7919 });
        checksum += jpeg(&img, cfg.camera.jpeg_quality).expect("jpeg").len() as u64;
    }
    let jpeg_ms = t0.elapsed().as_secs_f64() * 1e3 / n as f64;
    println!("noise + JPEG alone: {jpeg_ms:.2} ms/frame");
    println!("world build: {build:.3} s");
    println!("render only (1 thread):        {render_fps:7.1} frames/s  (checksum {checksum})");
    println!(
        "render + noise + JPEG (1 thr): {full_fps:7.1} frames/s  = {:.2} × render-only (baseline)",
        full_fps / render_fps
    );
    println!("mean JPEG size: {:.1} KB", bytes as f64 / n as f64 / 1024.0);
    let dir = std::env::temp_dir().join(format!("cogmap-sim-bench-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    let out = dir.join("bench.bag");
    let cfg60 = SimConfig { duration_s: 60.0, ..SimConfig::default() };
    let t0 = Instant::now();
    let s = simulate(&cfg60, &out, |_, _| {}).expect("simulate");
    let wall = t0.elapsed().as_secs_f64();
    let rate = s.duration_s / wall;
    println!(
        "simulate 60 s bag: {wall:.2} s wall → {rate:.1} s of bag per wall second ({} threads); {:.1} MB/min; \
         16-min bag ≈ {:.0} s (target < 120 s: {})",
        rayon::current_num_threads(),
        s.bag.bytes as f64 / 1e6 / (s.duration_s / 60.0),
        960.0 / rate,
        if 960.0 / rate < 120.0 { "met" } else { "NOT met" }
    );
    let _ = std::fs::remove_dir_all(&dir);
}
