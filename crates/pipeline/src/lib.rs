//! # cogmap-pipeline
//!
//! The SLAM system of Zeng, Li & Si in one process: local view cells, the Bayesian attractor network and the
//! experience map wired exactly as the ROS nodes wire them, so that an offline run and a ROS run of the same bag
//! make the same map.
//!
//! - [`SlamParams`]: every parameter (`config/irat.yaml`), one section per algorithm crate.
//! - [`stage`]: [`ViewStage`], [`AttractorStage`] and [`MapStage`], the handlers that the ROS nodes and the
//!   offline pipeline share; each orders its inputs by header stamp.
//! - [`Pipeline`]: the offline run: push a bag's messages in bag order, [`Pipeline::finish`] gives a
//!   [`RunResult`] (map, phases, actions, ground truth, quarter snapshots, counts and timings).
//! - [`RunRecord`]: what a run leaves for evaluation (`cogmap-eval`) and figures (`cogmap-figures`).
//!
//! No ROS, bags, files or plotting here: `cogmap-offline` feeds a bag in and writes the run directory; the
//! `cogmap-ros` nodes call the stages.
//!
//! ```
//! use cogmap_core::{Odometry, Pose2, Stamp};
//! use cogmap_pipeline::{Pipeline, SlamParams};
//! use cogmap_view::{Channels, Image};
//!
//! // A robot driving straight at 0.2 m/s, heading 140° (the iRat map's initial heading), past a
//! // corridor whose brightness changes every frame.
//! let mut p = Pipeline::new(SlamParams::default())?;
//! let heading = 140f64.to_radians();
//! for k in 0..60u32 {
//!     let s = f64::from(k) * 0.1;
//!     let t = Stamp::from_secs_f64(s);
//!     p.push_odometry(Odometry::new(t, 0.2, 0.0));
//!     p.push_ground_truth(t, Pose2::new(0.2 * s * heading.cos(), 0.2 * s * heading.sin(), heading));
//!     let img = Image::new(416, 240, Channels::Mono, vec![(k * 4) as u8; 416 * 240])?;
//!     p.push_image(t, &img)?;
//! }
//! let run = p.finish();
//! let e = cogmap_eval::evaluate(&run.record, &cogmap_eval::EvalOptions::default());
//! assert!(e.ate.unwrap().se2.stats.rmse < 0.01, "odometry is perfect here");
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```
#![deny(missing_docs)]

mod config_doc;
mod params;
mod pipeline;
mod record;
pub mod stage;

pub use params::{moved_key, ConfigError, SlamParams, MOVED_KEYS};
pub use pipeline::{Pipeline, PipelineError, RunCounts, RunResult, Summary, Timings};
pub use record::{
    ClosureCheck, Experience, GroundTruthSample, Link, ModulePhases, NeuralFrame, PhaseRecord, PhaseSet, RunRecord,
    Snapshot,
};
pub use stage::{AttractorStage, MapStage, StageCounts, ViewStage};
