//! # cogmap-offline: cogmap without ROS
//!
//! Everything the `cogmap` command does with files, between the message crates (`cogmap-bag`, `cogmap-msgs`)
//! and the pipeline, which must not know about bags:
//!
//! - [`run_bag`] → [`BagRun`]: the one place where a ROS 1 bag is fed to [`cogmap_pipeline::Pipeline`]
//!   (`cogmap run`, `cogmap figures` and the ROS end-to-end test's offline reference call it); [`BagTopics`]
//!   names the camera, odometry and ground-truth topics, [`RunOptions`] the worker threads and look-ahead,
//!   and [`Progress`] reports go to a callback (the command's progress bar).
//! - [`rundir`]: the run directory (`map.g2o`, CSV files, `summary.json`) written and read back.
//! - [`recorded`]: a run record rebuilt from a recorded ROS run (cogmap's or OpenRatSLAM's), with loop
//!   closures counted from the map.
//!
//! ## Views prepared ahead
//! Decoding a camera image and building its view template (about 0.6 ms per iRat frame, OpenRatSLAM steps
//! 1–3) depend only on the parameters, not on the templates learned so far, so [`run_bag`] does them on
//! worker threads, ahead of the pipeline, which matches, integrates and maps in bag order on the calling
//! thread. One reader thread reads the bag and deals the messages in batches of [`RunOptions::batch`], batch
//! `k` to worker `k mod W`; the calling thread takes the results back from worker `k mod W` in the same order,
//! so the pipeline sees exactly the sequence the single-threaded loop produces, and the run is bit-identical
//! to it (`tests/parallel.rs`). Channels are bounded: at most [`RunOptions::look_ahead`] messages are in
//! flight.
//!
//! ```no_run
//! use cogmap_offline::{run_bag, RunOptions};
//! use cogmap_pipeline::SlamParams;
//! let run = run_bag("bags/irat_synth.bag".as_ref(), SlamParams::default(), &RunOptions::default(), |_| {})?;
//! println!("{} templates, {} skipped", run.result.summary.counts.templates, run.skipped);
//! # Ok::<(), cogmap_offline::IoError>(())
//! ```
#![deny(missing_docs)]

pub mod recorded;
mod records;
mod run;
pub mod rundir;

pub use records::map_edge;
pub use run::{run_bag, BagRun, BagTopics, InputProblem, IoError, Progress, RunOptions, StampStats};
