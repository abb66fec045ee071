//! # cogmap-slam
//!
//! The SLAM system of Zeng, Li & Si in one process, and what is measured and drawn from it:
//!
//! - [`SlamParams`]: every parameter (`config/irat.yaml`), one section per algorithm crate.
//! - [`stage`]: [`ViewStage`], [`AttractorStage`] and [`MapStage`], the handlers that the ROS nodes and
//!   the offline pipeline share; each orders its inputs by header stamp (DESIGN §7).
//! - [`Pipeline`]: the offline run: push a bag's messages in bag order, [`Pipeline::finish`] gives a
//!   [`RunResult`] (map, phases, actions, ground truth, quarter snapshots, counts and timings) that
//!   [`RunResult::write`] stores as a run directory.
//! - [`eval`]: ATE after SE(2)/Sim(2) alignment, loop-closure precision and phase coherence of a
//!   [`RunRecord`], plus TUM export for evo.
//! - [`figures`]: firing-rate maps and the paper's Figs. 2–6 as PNG.
//!
//! No ROS here: bags are read by the `cogmap` command, which converts messages with
//! `cogmap_msgs::convert` and pushes plain `cogmap_core` values.
//!
//! ```
//! use cogmap_core::{Odometry, Pose2, Stamp};
//! use cogmap_slam::{eval, Pipeline, SlamParams};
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
//! let e = eval::evaluate(&run.record, &eval::EvalOptions::default());
//! assert!(e.ate.unwrap().se2.stats.rmse < 0.01, "odometry is perfect here");
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```
#![deny(missing_docs)]

pub mod eval;
pub mod figures;
mod output;
mod params;
mod pipeline;
mod record;
pub mod stage;

pub use output::{parse_stamp, prepare_run_dir, write_atomic, RecordError, RUN_FILES};
pub use params::{ConfigError, SlamParams};
pub use pipeline::{Pipeline, PipelineError, RunCounts, RunResult, Summary, Timings};
pub use record::{
    ExperienceRecord, GroundTruthSample, LinkRecord, NeuralFrame, PhaseRecord, PhaseSet, RunRecord, Snapshot,
};
pub use stage::{AttractorStage, MapStage, StageCounts, ViewStage};
