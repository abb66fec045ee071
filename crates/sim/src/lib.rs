//! # cogmap-sim
//!
//! A synthetic stand-in for the iRat 2011 Australia bag (which cannot be downloaded here), made
//! to the published facts of the real bag (topics, rates, image size, the odometry drift measured on it), so that every later measurement runs on a
//! recording with the real one's topics, rates, image size, drift and look.
//!
//! - [`World`]: a rat-scale road maze ([`World::irat_maze`]: 3.0 × 2.4 m, 0.25 m corridors, five
//!   loops, T/X junctions, a diagonal; or [`World::along_path`] around a recorded path), low sand
//!   walls (≈ 10 % of the wall pieces share a texture: perceptual aliasing on purpose), landmark
//!   billboards and a painted backdrop (sky, clouds, palms, bushes) that never repeats.
//! - [`render`]: a column ray caster (pinhole, [`Camera`]: 416 × 240, hfov 70°, 5 cm high);
//!   [`apply_sensor`] adds gain and pixel noise.
//! - [`Trajectory`]: laps over the road graph in both directions (pure pursuit, OU speed and
//!   lateral wander, |ω| ≤ 60°/s) or a CSV path ([`load_trajectory`]).
//! - [`OdometryModel`]: `v_odo = k_v·v·(1+ε_v)`, `ω_odo = k_ω·ω + b_ω(t) + ε_ω` with presets
//!   [`Preset::Ideal`], [`Preset::Irat`], [`Preset::Hard`]; [`odometry_samples`] gives a run's
//!   odometry without rendering.
//! - [`simulate`]: everything into a ROS 1 bag ([`CAMERA_TOPIC`], [`ODOM_TOPIC`], [`POSE_TOPIC`],
//!   optionally [`OVERHEAD_IMAGE_TOPIC`]) plus the exact ground truth `<out>.gt.csv`
//!   ([`ground_truth_path`]). One 20 Hz clock from 1322458898 s (the real recording's start),
//!   ~10 % of camera frames dropped, ±2 ms jitter, receive time = header stamp. Frames render in
//!   parallel from per-frame draws made in advance: the same seed gives the same bag, byte for byte.
//!   Default chunk compression is LZ4 (JPEG payloads gain < 5 % from bz2, which is ~20× slower).
//!
//! ```
//! use cogmap_core::Pose2;
//! use cogmap_sim::{render, Camera, OdometryModel, OdometryNoise, Preset, WorldParams, World};
//! use rand::SeedableRng;
//!
//! // A short straight corridor, viewed along its axis.
//! let world = World::along_path(&[[0.0, 0.0], [0.5, 0.0], [1.0, 0.1]], &WorldParams::default(), 1);
//! let img = render(&world, Pose2::new(0.1, 0.0, 0.0), &Camera::default());
//! assert_eq!(img.dimensions(), (416, 240));
//! // The road floor at the bottom is dark, the painted sky at the top bright.
//! let lum = |y: u32| img.get_pixel(208, y).0.iter().map(|&c| u32::from(c)).sum::<u32>() / 3;
//! assert!(lum(235) < 80 && lum(5) > 120, "{} {}", lum(235), lum(5));
//!
//! // Ideal odometry reports the true twist; the iRat preset under-reads distance by k_v = 0.92.
//! let rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
//! let mut ideal = OdometryModel::new(&OdometryNoise::preset(Preset::Ideal), rng.clone());
//! assert_eq!(ideal.measure(0.1, 0.2, 0.05), (0.1, 0.2));
//! let mut irat = OdometryModel::new(&OdometryNoise::preset(Preset::Irat), rng);
//! let (v, _) = irat.measure(0.1, 0.0, 0.05);
//! assert!((v - 0.092).abs() < 0.015);
//! ```
#![deny(missing_docs)]

mod config;
mod error;
mod fastmath;
mod geometry;
mod noise;
mod odometry;
mod render;
mod roads;
mod sim;
mod textures;
mod trajectory;
mod world;

pub use config::{
    BagCompression, CameraParams, GroundTruthNoise, MotionParams, OdometryNoise, Preset, SimConfig, TimingParams,
    WorldParams,
};
pub use error::SimError;
pub use geometry::{WallSegment, P2};
pub use odometry::{arc_twist, integrate_arc, OdometryModel};
pub use render::{apply_sensor, overhead_background, render, render_overhead, Camera, SensorDraw};
pub use roads::{RoadEdge, RoadGraph};
pub use sim::{
    ground_truth_path, jpeg, odometry_samples, scene, simulate, OdometrySample, SimSummary, CAMERA_FRAME, CAMERA_TOPIC,
    JPEG_FORMAT, ODOM_TOPIC, OVERHEAD_IMAGE_TOPIC, POSE_TOPIC,
};
pub use trajectory::{load_trajectory, Trajectory, MOTION_DT};
pub use world::{Billboard, World};
