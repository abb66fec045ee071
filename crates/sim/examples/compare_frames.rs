//! Writes a PNG montage: four synthetic frames (top row) above four real iRat frames (bottom row).
//!
//! ```text
//! cargo run -p cogmap-sim --release --example compare_frames -- docs/img/frames.png [REAL_FRAMES_DIR]
//! ```
//! The real frames are read at run time from `REAL_FRAMES_DIR` (default
//! `/work/shared/data/irat/frames`); nothing of them is stored in the repository.
use cogmap_sim::{apply_sensor, render, Camera, SensorDraw, SimConfig, Trajectory, World};
use image::{imageops, RgbImage};
use rand::SeedableRng;
use std::path::PathBuf;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args = std::env::args().skip(1);
    let out = PathBuf::from(args.next().ok_or("usage: compare_frames OUT.png [REAL_FRAMES_DIR]")?);
    let real_dir = PathBuf::from(args.next().unwrap_or_else(|| "/work/shared/data/irat/frames".into()));
    let cfg = SimConfig::default();
    let world = World::irat_maze(&cfg.world, cfg.seed);
    let roads = world.roads().ok_or("default maze has roads")?;
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(cfg.seed);
    let traj = Trajectory::generate(roads, &cfg.motion, 200.0, &mut rng);
    let cam = Camera::from(&cfg.camera);
    let (w, h) = (cam.width, cam.height);
    let mut canvas = RgbImage::new(4 * w, 2 * h);
    for (k, t) in [12.0, 31.0, 58.0, 97.0].into_iter().enumerate() {
        let mut img = render(&world, traj.pose_at(t), &cam);
        apply_sensor(&mut img, &SensorDraw { gain: 1.0, sigma: 3.0, offset: 977 * k as u32 });
        imageops::replace(&mut canvas, &img, i64::from(k as u32 * w), 0);
    }
    let names = ["A_000033.png", "A_000036.png", "B_000000.png", "B_000004.png"];
    for (k, n) in names.iter().enumerate() {
        let p = real_dir.join(n);
        let img = image::open(&p).map_err(|e| format!("{}: {e}", p.display()))?.to_rgb8();
        let img = imageops::resize(&img, w, h, imageops::FilterType::Triangle);
        imageops::replace(&mut canvas, &img, i64::from(k as u32 * w), i64::from(h));
    }
    canvas.save(&out)?;
    eprintln!("wrote {}", out.display());
    Ok(())
}
