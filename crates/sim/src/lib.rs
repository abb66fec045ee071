//! # cogmap-sim
//!
//! A synthetic iRat-like recording (to be completed).
#![deny(missing_docs)]

mod config;
mod error;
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
pub use render::{apply_sensor, overhead_background, render, render_overhead, Camera, SensorDraw};
pub use roads::{RoadEdge, RoadGraph};
pub use world::{Billboard, World};
pub use odometry::{arc_twist, integrate_arc, OdometryModel};
pub use trajectory::{load_trajectory, Trajectory, MOTION_DT};
pub use sim::{
    ground_truth_path, jpeg, odometry_samples, scene, simulate, OdometrySample, SimSummary, CAMERA_FRAME, CAMERA_TOPIC, JPEG_FORMAT, ODOM_TOPIC,
    OVERHEAD_IMAGE_TOPIC, POSE_TOPIC,
};
