//! # cogmap-core
//!
//! The few plain types that cogmap's algorithm crates (`cogmap-view`, `cogmap-attractor`,
//! `cogmap-expmap`, `cogmap-slam`) exchange, so that none of them needs ROS or another algorithm
//! crate to talk to its neighbours:
//!
//! - [`Stamp`]: a header time stamp in integer nanoseconds (exact ordering, no float ties);
//! - [`angle`]: the angle helpers of OpenRatSLAM (`clip_rad_180`, `clip_rad_360`,
//!   `get_signed_delta_rad`) and weighted circular means;
//! - [`Pose2`]: a planar pose `(x, y, θ)` in metres and radians;
//! - [`Odometry`] and [`OdometryClock`]: a twist sample and the one place that turns header stamps
//!   into a safe `Δt` (first sample, stamps going backwards, gaps, NaN/Inf);
//! - [`ViewTemplate`], [`TopologicalAction`], [`MapCorrection`]: the contents of the messages that
//!   flow local view → attractor → experience map → attractor.
//!
//! ```
//! use cogmap_core::{angle, Odometry, OdometryClock, OdomStep, Stamp};
//! let mut clock = OdometryClock::default();
//! assert!(matches!(clock.step(&Odometry::new(Stamp::from_secs_f64(1.0), 0.1, 0.0)), OdomStep::First));
//! let step = clock.step(&Odometry::new(Stamp::from_secs_f64(1.05), 0.1, 0.2));
//! assert!(matches!(step, OdomStep::Move { dt, .. } if (dt - 0.05).abs() < 1e-9));
//! assert!((angle::wrap_pi(3.0 * std::f64::consts::PI) - std::f64::consts::PI).abs() < 1e-12);
//! ```
#![deny(missing_docs)]

pub mod angle;
mod odometry;
mod stamp;
mod types;

pub use odometry::{InvalidOdometryParam, OdomStep, Odometry, OdometryClock, OdometryParams, OdometryRejection};
pub use stamp::Stamp;
pub use types::{ActionKind, CorrectionEntry, MapCorrection, Pose2, TopologicalAction, ViewTemplate};
