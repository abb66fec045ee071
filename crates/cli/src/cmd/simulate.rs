//! `cogmap simulate`: render a synthetic iRat-like bag (logic in `cogmap_sim`).
use anyhow::Context;
use cogmap_sim::{BagCompression, OdometryNoise, Preset, SimConfig};
use std::path::PathBuf;

/// Arguments of `cogmap simulate`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Length of the recording, seconds (default 960; with --trajectory, the file's span).
    #[arg(long, allow_hyphen_values = true)]
    pub duration: Option<f64>,
    /// Output bag; the exact ground truth goes to `<out>.gt.csv`.
    #[arg(long, default_value = "bags/irat_synth.bag")]
    pub out: PathBuf,
    /// Seed of every random draw (same seed → same bag, byte for byte).
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Odometry drift preset: ideal, irat or hard.
    #[arg(long, default_value = "irat")]
    pub preset: String,
    /// Drive along this CSV (columns stamp, x, y, yaw; e.g. the real iRat ground truth) in a maze
    /// built around it.
    #[arg(long)]
    pub trajectory: Option<PathBuf>,
    /// Horizontal field of view, degrees [default: 70].
    #[arg(long)]
    pub hfov: Option<f64>,
    /// Camera height above the floor, metres [default: 0.05].
    #[arg(long)]
    pub camera_height: Option<f64>,
    /// Bag chunk compression.
    #[arg(long, value_enum, default_value_t = CompressionArg::Lz4)]
    pub compression: CompressionArg,
    /// Also write /overhead/camera/image/compressed (320×240 top view, 2 Hz).
    #[arg(long)]
    pub overhead_image: bool,
    /// Probability of dropping a camera frame [default: 0.1].
    #[arg(long)]
    pub drop_probability: Option<f64>,
    /// Stamp jitter half-width, seconds [default: 0.002].
    #[arg(long)]
    pub jitter: Option<f64>,
    /// JPEG quality 1–100 [default: 85].
    #[arg(long)]
    pub jpeg_quality: Option<u8>,
    /// Override the preset's distance scale k_v.
    #[arg(long)]
    pub k_v: Option<f64>,
    /// Override the relative speed noise σ_v.
    #[arg(long)]
    pub sigma_v: Option<f64>,
    /// Override the yaw-rate scale k_ω.
    #[arg(long)]
    pub k_omega: Option<f64>,
    /// Override the per-run spread of k_ω.
    #[arg(long)]
    pub k_omega_sigma: Option<f64>,
    /// Override the initial yaw-rate bias b_ω, rad/s.
    #[arg(long, allow_hyphen_values = true)]
    pub b_omega: Option<f64>,
    /// Override the bias random walk, rad/s/√s.
    #[arg(long)]
    pub b_omega_walk: Option<f64>,
    /// Override the yaw-rate noise σ_ω, rad/s.
    #[arg(long)]
    pub sigma_omega: Option<f64>,
}

/// `--compression` values.
#[derive(Debug, Clone, Copy, clap::ValueEnum)]
pub enum CompressionArg {
    /// Uncompressed chunks.
    None,
    /// LZ4 chunks (default).
    Lz4,
    /// BZ2 chunks.
    Bz2,
}

/// The configuration the flags describe.
fn config(a: &Args) -> anyhow::Result<SimConfig> {
    let preset: Preset = a.preset.parse()?;
    let mut c = SimConfig {
        seed: a.seed,
        trajectory: a.trajectory.clone(),
        overhead_image: a.overhead_image,
        ..Default::default()
    };
    c.duration_s = match (a.duration, &a.trajectory) {
        (Some(d), _) => d,
        (None, Some(_)) => 86_400.0,
        (None, None) => 960.0,
    };
    c.compression = match a.compression {
        CompressionArg::None => BagCompression::None,
        CompressionArg::Lz4 => BagCompression::Lz4,
        CompressionArg::Bz2 => BagCompression::Bz2,
    };
    let o: &mut OdometryNoise = &mut c.odometry;
    *o = OdometryNoise::preset(preset);
    let set = |dst: &mut f64, v: Option<f64>| {
        if let Some(v) = v {
            *dst = v;
        }
    };
    set(&mut o.k_v, a.k_v);
    set(&mut o.sigma_v, a.sigma_v);
    set(&mut o.k_omega, a.k_omega);
    set(&mut o.k_omega_sigma, a.k_omega_sigma);
    set(&mut o.b_omega, a.b_omega);
    set(&mut o.b_omega_walk, a.b_omega_walk);
    set(&mut o.sigma_omega, a.sigma_omega);
    set(&mut c.camera.hfov_deg, a.hfov);
    set(&mut c.camera.height_m, a.camera_height);
    set(&mut c.timing.drop_probability, a.drop_probability);
    set(&mut c.timing.jitter_s, a.jitter);
    if let Some(q) = a.jpeg_quality {
        c.camera.jpeg_quality = q;
    }
    c.validate()?;
    Ok(c)
}

/// Runs `cogmap simulate`.
pub fn run(args: Args) -> anyhow::Result<()> {
    let cfg = config(&args)?;
    let mut bar = crate::progress::Progress::new("rendering", "frames");
    let started = std::time::Instant::now();
    let s = cogmap_sim::simulate(&cfg, &args.out, |done, total| bar.set(done as u64, total as u64))
        .with_context(|| format!("cogmap simulate --out {}", args.out.display()))?;
    bar.finish();
    let wall = started.elapsed().as_secs_f64();
    println!(
        "wrote {} ({:.1} MB, {} messages): {:.1} s, {:.1} m driven, {} frames, {} odometry, {} poses{}; \
         ground truth {}; k_ω {:.4}, final b_ω {:.4} rad/s; {:.1} s of bag per wall second",
        s.bag.path.display(),
        s.bag.bytes as f64 / 1e6,
        s.bag.messages,
        s.duration_s,
        s.distance_m,
        s.camera_frames,
        s.odometry_messages,
        s.pose_messages,
        if s.overhead_images > 0 { format!(", {} overhead images", s.overhead_images) } else { String::new() },
        s.ground_truth_csv.display(),
        s.k_omega,
        s.final_bias,
        s.duration_s / wall,
    );
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::Parser;

    #[derive(Debug, Parser)]
    struct Cli {
        #[command(flatten)]
        args: Args,
    }

    fn cfg(argv: &[&str]) -> anyhow::Result<SimConfig> {
        let cli = Cli::try_parse_from(std::iter::once("simulate").chain(argv.iter().copied()))?;
        config(&cli.args)
    }

    #[test]
    fn flags_map_to_the_config_and_bad_values_name_the_flag() {
        let c = cfg(&["--preset", "hard", "--k-v", "0.8", "--b-omega", "-0.01", "--hfov", "90"]).unwrap();
        assert_eq!((c.odometry.k_v, c.odometry.b_omega, c.camera.hfov_deg, c.duration_s), (0.8, -0.01, 90.0, 960.0));
        let e = format!("{:#}", cfg(&["--preset", "fast"]).unwrap_err());
        assert!(e.contains("--preset") && e.contains("fast"), "{e}");
        let e = format!("{:#}", cfg(&["--duration", "-5"]).unwrap_err());
        assert!(e.contains("--duration"), "{e}");
        let e = format!("{:#}", cfg(&["--duration", "0"]).unwrap_err());
        assert!(e.contains("--duration"), "{e}");
        assert_eq!(cfg(&["--trajectory", "x.csv"]).unwrap().duration_s, 86_400.0);
    }
}
