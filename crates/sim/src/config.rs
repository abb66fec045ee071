//! [`SimConfig`]: every number of the simulation, with the iRat values as defaults.
use crate::SimError;
use serde::{Deserialize, Serialize};
use std::path::PathBuf;

/// Odometry drift presets (`--preset`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Preset {
    /// No noise, no scale error, no bias: the odometry is the true twist.
    Ideal,
    /// The drift measured on the real iRat run (its first 218 s against the overhead ground truth).
    Irat,
    /// Worse than the iRat: `k_v` 0.85, `b_ω` 0.02 rad/s.
    Hard,
}

impl std::str::FromStr for Preset {
    type Err = SimError;
    fn from_str(s: &str) -> Result<Self, SimError> {
        match s {
            "ideal" => Ok(Preset::Ideal),
            "irat" => Ok(Preset::Irat),
            "hard" => Ok(Preset::Hard),
            other => Err(SimError::InvalidOption {
                option: "--preset",
                reason: format!("unknown preset {other:?} (expected ideal, irat or hard)"),
            }),
        }
    }
}

/// Bag chunk compression.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum BagCompression {
    /// Uncompressed chunks.
    None,
    /// LZ4 chunks (fast; JPEG payloads barely compress anyway).
    Lz4,
    /// BZ2 chunks (slow, what `rosbag record -j` makes).
    Bz2,
}

/// The odometry error model:
///
/// ```text
/// v_odo = k_v · v · (1 + ε_v),          ε_v ~ N(0, σ_v²)
/// ω_odo = k_ω · ω + b_ω(t) + ε_ω,       ε_ω ~ N(0, σ_ω²),  k_ω = k_ω0 + N(0, σ_kω²) once per run
/// b_ω(t + Δt) = b_ω(t) + N(0, σ_b² Δt)  (random walk, b_ω(0) = b_ω0)
/// ```
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct OdometryNoise {
    /// Distance scale `k_v` of the forward speed, dimensionless (default: `0.92`, the real iRat under-reads 5–12 %).
    pub k_v: f64,
    /// Relative forward-speed noise `σ_v` per message, dimensionless (default: `0.03`).
    pub sigma_v: f64,
    /// Nominal yaw-rate scale `k_ω0`, dimensionless (default: `1.0`).
    pub k_omega: f64,
    /// Spread `σ_kω` of the per-run yaw-rate scale around `k_ω0`, dimensionless (default: `0.03`).
    pub k_omega_sigma: f64,
    /// Initial yaw-rate bias `b_ω0`, rad/s (default: `0.01`, ≈ 0.6°/s as measured).
    pub b_omega: f64,
    /// Random-walk intensity `σ_b` of the bias, rad/s/√s (default: `0.001`).
    pub b_omega_walk: f64,
    /// Yaw-rate white noise `σ_ω` per message, rad/s (default: `0.02`).
    pub sigma_omega: f64,
}

impl Default for OdometryNoise {
    fn default() -> Self {
        OdometryNoise::preset(Preset::Irat)
    }
}

impl OdometryNoise {
    /// The numbers of a preset.
    pub fn preset(p: Preset) -> Self {
        let irat = OdometryNoise {
            k_v: 0.92,
            sigma_v: 0.03,
            k_omega: 1.0,
            k_omega_sigma: 0.03,
            b_omega: 0.01,
            b_omega_walk: 0.001,
            sigma_omega: 0.02,
        };
        match p {
            Preset::Irat => irat,
            Preset::Hard => OdometryNoise { k_v: 0.85, b_omega: 0.02, ..irat },
            Preset::Ideal => OdometryNoise {
                k_v: 1.0,
                sigma_v: 0.0,
                k_omega: 1.0,
                k_omega_sigma: 0.0,
                b_omega: 0.0,
                b_omega_walk: 0.0,
                sigma_omega: 0.0,
            },
        }
    }
}

/// The onboard camera.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct CameraParams {
    /// Image width, pixels (default: `416`, the iRat's).
    pub width: u32,
    /// Image height, pixels (default: `240`).
    pub height: u32,
    /// Horizontal field of view, degrees (default: `70`; the real value is unknown, frames look wide).
    pub hfov_deg: f64,
    /// Height of the optical centre above the floor, metres (default: `0.05`).
    pub height_m: f64,
    /// Per-frame gain spread: gain ~ U(1 − g, 1 + g), dimensionless (default: `0.02`; at 0.05 the
    /// frame-to-frame gain change alone used up half of the 0.03 match threshold and revisits were rarely
    /// recognised).
    pub gain_spread: f64,
    /// Per-pixel Gaussian noise σ, in 8-bit levels (default: `3.0`, i.e. 3/255).
    pub pixel_noise: f64,
    /// JPEG quality, 1–100 (default: `85`).
    pub jpeg_quality: u8,
}

impl Default for CameraParams {
    fn default() -> Self {
        CameraParams {
            width: 416,
            height: 240,
            hfov_deg: 70.0,
            height_m: 0.05,
            gain_spread: 0.02,
            pixel_noise: 3.0,
            jpeg_quality: 85,
        }
    }
}

/// The one clock of the recording.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TimingParams {
    /// Nominal rate of camera, odometry and ground truth, Hz (default: `20`).
    pub rate_hz: f64,
    /// Probability that a camera frame (and its ground-truth pose) is dropped, i.i.d. (default: `0.1`).
    pub drop_probability: f64,
    /// Stamp jitter: stamps are the tick plus U(−j, j), seconds (default: `0.002`).
    pub jitter_s: f64,
    /// Header stamp of the first tick, seconds since the Unix epoch (default: `1322458898`, the real
    /// recording's start, 2011-11-28 05:41:38 UTC).
    pub start_time_s: f64,
}

impl Default for TimingParams {
    fn default() -> Self {
        TimingParams { rate_hz: 20.0, drop_probability: 0.1, jitter_s: 0.002, start_time_s: 1_322_458_898.0 }
    }
}

/// How the robot drives (generated routes only; a `--trajectory` file is followed as given).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct MotionParams {
    /// Mean cruising speed, m/s (default: `0.10`, the real mean).
    pub speed: f64,
    /// Stationary σ of the Ornstein–Uhlenbeck speed, m/s (default: `0.01`).
    pub speed_sigma: f64,
    /// Target speed in turns, m/s (default: `0.06`).
    pub turn_speed: f64,
    /// Speed clamp `[min, max]`, m/s (default: `[0.05, 0.12]`).
    pub speed_range: [f64; 2],
    /// Largest |yaw rate|, degrees/s (default: `60`, the real p99).
    pub max_yaw_rate_deg: f64,
    /// Stationary σ of the lateral wander around the centre line, metres (default: `0.015`).
    pub lateral_sigma: f64,
    /// Correlation time of the lateral wander, seconds (default: `3.0`).
    pub lateral_tau_s: f64,
    /// Pure-pursuit look-ahead distance, metres (default: `0.10`).
    pub lookahead_m: f64,
}

impl Default for MotionParams {
    fn default() -> Self {
        MotionParams {
            speed: 0.10,
            speed_sigma: 0.01,
            turn_speed: 0.06,
            speed_range: [0.05, 0.12],
            max_yaw_rate_deg: 60.0,
            lateral_sigma: 0.015,
            lateral_tau_s: 3.0,
            lookahead_m: 0.10,
        }
    }
}

/// The maze.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct WorldParams {
    /// Corridor (road) width between the walls, metres (default: `0.25`).
    pub corridor_width: f64,
    /// Wall height, metres (default: `0.08`; in the real frames the walls' tops are 1.5–2 camera heights up).
    pub wall_height: f64,
    /// Billboard height, metres (default: `0.15`).
    pub billboard_height: f64,
    /// Gap between the outermost wall and the painted backdrop, metres (default: `0.35`).
    pub backdrop_margin: f64,
    /// Fraction of wall pieces that copy another piece's texture (perceptual aliasing) (default: `0.1`).
    pub alias_fraction: f64,
    /// Length of one textured wall piece, metres (default: `0.4`).
    pub piece_length: f64,
}

impl Default for WorldParams {
    fn default() -> Self {
        WorldParams {
            corridor_width: 0.25,
            wall_height: 0.08,
            billboard_height: 0.15,
            backdrop_margin: 0.35,
            alias_fraction: 0.1,
            piece_length: 0.4,
        }
    }
}

/// Ground-truth (`/overhead/pose`) measurement noise.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct GroundTruthNoise {
    /// Position σ per axis, metres (default: `0.002`, the real jitter).
    pub sigma_xy: f64,
    /// Yaw σ, degrees (default: `1.0`).
    pub sigma_yaw_deg: f64,
}

impl Default for GroundTruthNoise {
    fn default() -> Self {
        GroundTruthNoise { sigma_xy: 0.002, sigma_yaw_deg: 1.0 }
    }
}

/// Everything [`simulate`](crate::simulate) needs.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SimConfig {
    /// Length of the recording, seconds (default: `960`). With a trajectory file the file's span caps it.
    pub duration_s: f64,
    /// Seed of every random draw; the same seed gives the same bag byte for byte (default: `1`).
    pub seed: u64,
    /// Drive along this CSV (`bag_t,stamp,x,y,yaw`) in a maze built around it instead of the road maze
    /// (default: none).
    pub trajectory: Option<PathBuf>,
    /// Also write `/overhead/camera/image/compressed`, a 320 × 240 top view at 2 Hz (default: `false`).
    pub overhead_image: bool,
    /// Bag chunk compression (default: `lz4`).
    pub compression: BagCompression,
    /// Camera.
    pub camera: CameraParams,
    /// Clock, drops, jitter, start time.
    pub timing: TimingParams,
    /// Odometry error model.
    pub odometry: OdometryNoise,
    /// Ground-truth noise.
    pub ground_truth: GroundTruthNoise,
    /// Driving.
    pub motion: MotionParams,
    /// Maze geometry.
    pub world: WorldParams,
}

impl Default for SimConfig {
    fn default() -> Self {
        SimConfig {
            duration_s: 960.0,
            seed: 1,
            trajectory: None,
            overhead_image: false,
            compression: BagCompression::Lz4,
            camera: CameraParams::default(),
            timing: TimingParams::default(),
            odometry: OdometryNoise::default(),
            ground_truth: GroundTruthNoise::default(),
            motion: MotionParams::default(),
            world: WorldParams::default(),
        }
    }
}

fn check(ok: bool, option: &'static str, reason: impl FnOnce() -> String) -> Result<(), SimError> {
    if ok {
        Ok(())
    } else {
        Err(SimError::InvalidOption { option, reason: reason() })
    }
}

impl SimConfig {
    /// Checks every number; the error names the CLI flag.
    ///
    /// # Errors
    /// [`SimError::InvalidOption`] for the first bad value.
    pub fn validate(&self) -> Result<(), SimError> {
        let d = self.duration_s;
        check(d.is_finite() && d > 0.0, "--duration", || format!("must be a positive number of seconds, got {d}"))?;
        check(d <= 86_400.0, "--duration", || format!("{d} s is more than a day"))?;
        let c = &self.camera;
        check((1.0..=170.0).contains(&c.hfov_deg), "--hfov", || {
            format!("must be in 1–170 degrees, got {}", c.hfov_deg)
        })?;
        let w = &self.world;
        check(c.height_m > 0.0 && c.height_m < w.wall_height, "--camera-height", || {
            format!("must be in (0, wall height {} m), got {}", w.wall_height, c.height_m)
        })?;
        check(c.width >= 16 && c.height >= 16 && c.width <= 4096 && c.height <= 4096, "camera.width/height", || {
            format!("{}x{} is not a usable image size", c.width, c.height)
        })?;
        check((1..=100).contains(&c.jpeg_quality), "camera.jpeg_quality", || format!("{}", c.jpeg_quality))?;
        check(c.gain_spread >= 0.0 && c.gain_spread < 1.0, "camera.gain_spread", || format!("{}", c.gain_spread))?;
        check(c.pixel_noise >= 0.0 && c.pixel_noise <= 64.0, "camera.pixel_noise", || format!("{}", c.pixel_noise))?;
        let t = &self.timing;
        check(t.rate_hz > 0.0 && t.rate_hz <= 1000.0, "timing.rate_hz", || format!("{}", t.rate_hz))?;
        check((0.0..1.0).contains(&t.drop_probability), "--drop-probability", || {
            format!("must be in [0, 1), got {}", t.drop_probability)
        })?;
        check(t.jitter_s >= 0.0 && t.jitter_s < 0.25 / t.rate_hz, "--jitter", || {
            format!("must be in [0, a quarter period), got {}", t.jitter_s)
        })?;
        check(t.start_time_s > 0.0 && t.start_time_s < 4.0e9, "timing.start_time_s", || format!("{}", t.start_time_s))?;
        let o = &self.odometry;
        for (v, name) in [
            (o.k_v, "--k-v"),
            (o.sigma_v, "--sigma-v"),
            (o.k_omega, "--k-omega"),
            (o.k_omega_sigma, "--k-omega-sigma"),
            (o.b_omega_walk, "--b-omega-walk"),
            (o.sigma_omega, "--sigma-omega"),
        ] {
            check(v.is_finite() && v >= 0.0, name, || format!("must be a finite number ≥ 0, got {v}"))?;
        }
        check(o.b_omega.is_finite(), "--b-omega", || format!("must be finite, got {}", o.b_omega))?;
        let m = &self.motion;
        check(
            m.speed_range[0] > 0.0 && m.speed_range[0] <= m.speed && m.speed <= m.speed_range[1],
            "motion.speed",
            || format!("need 0 < min ≤ speed ≤ max, got {} in {:?}", m.speed, m.speed_range),
        )?;
        check(m.max_yaw_rate_deg > 5.0, "motion.max_yaw_rate_deg", || format!("{}", m.max_yaw_rate_deg))?;
        check(m.lateral_sigma >= 0.0 && m.lateral_sigma < w.corridor_width / 6.0, "motion.lateral_sigma", || {
            format!("{} is too wide for a {} m corridor", m.lateral_sigma, w.corridor_width)
        })?;
        check(w.corridor_width >= 0.12 && w.corridor_width <= 2.0, "world.corridor_width", || {
            format!("{}", w.corridor_width)
        })?;
        check((0.0..=0.5).contains(&w.alias_fraction), "world.alias_fraction", || format!("{}", w.alias_fraction))?;
        check(w.piece_length >= 0.05, "world.piece_length", || format!("{}", w.piece_length))?;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    #[test]
    fn presets_and_validation() {
        assert_eq!("hard".parse::<Preset>().ok(), Some(Preset::Hard));
        let e = "fast".parse::<Preset>().unwrap_err().to_string();
        assert!(e.contains("--preset") && e.contains("fast"), "{e}");
        assert_eq!(OdometryNoise::preset(Preset::Hard).k_v, 0.85);
        assert_eq!(OdometryNoise::preset(Preset::Ideal).sigma_omega, 0.0);
        let mut c = SimConfig::default();
        c.validate().unwrap();
        c.duration_s = -1.0;
        assert!(c.validate().unwrap_err().to_string().contains("--duration"));
        c.duration_s = 0.0;
        assert!(c.validate().unwrap_err().to_string().contains("--duration"));
    }
    #[test]
    fn unknown_config_key_fails() {
        let bad = serde_json::from_str::<SimConfig>(r#"{"duration_s": 5.0, "durashun": 1}"#);
        assert!(bad.unwrap_err().to_string().contains("durashun"));
        let ok: SimConfig = serde_json::from_str(r#"{"duration_s": 5.0, "odometry": {"k_v": 0.9}}"#).unwrap();
        assert_eq!((ok.duration_s, ok.odometry.k_v, ok.odometry.sigma_v), (5.0, 0.9, 0.03));
    }
}
