//! # cogmap-io: a bag into the offline pipeline
//!
//! The one place where a ROS 1 bag is fed to [`cogmap_slam::Pipeline`]: `cogmap run` (and `figures`) and the
//! ROS end-to-end test's offline reference both call [`run_bag`]. It sits between the message crates
//! (`cogmap-bag`, `cogmap-msgs`) and the algorithm crates, which must not know about bags (DESIGN.md §1).
//!
//! ## Principal types
//! - [`BagTopics`]: camera (`sensor_msgs/CompressedImage`), odometry (`nav_msgs/Odometry`) and ground-truth
//!   (`geometry_msgs/PoseStamped`) topics; `Default` is the iRat bag's.
//! - [`RunOptions`]: topics, worker threads and look-ahead.
//! - [`run_bag`] → [`BagRun`]: the pipeline's [`RunResult`](cogmap_slam::RunResult) and the messages skipped (the first named with
//!   topic and stamp); [`Progress`] reports go to a callback (the command's progress bar).
//! - [`link_record`]: a recorded `TopologicalEdge` as the run's [`LinkRecord`](cogmap_slam::LinkRecord).
//!
//! ## Views prepared ahead
//! Decoding a camera image and building its view template (about 0.6 ms per iRat frame, OpenRatSLAM steps
//! 1–3) depend only on the parameters, not on the templates learned so far, so [`run_bag`] does them on
//! worker threads, ahead of the pipeline, which matches, integrates and maps in bag order on the calling
//! thread. One reader thread reads the bag and deals message `k` to worker `k mod W`; the calling thread takes
//! the results back from worker `k mod W` in the same order, so the pipeline sees exactly the sequence the
//! single-threaded loop produces, and the run is bit-identical to it (`tests/parallel.rs`). Channels are
//! bounded: at most [`RunOptions::look_ahead`] messages are in flight.
//!
//! ```no_run
//! use cogmap_io::{run_bag, RunOptions};
//! use cogmap_slam::SlamParams;
//! let run = run_bag("bags/irat_synth.bag".as_ref(), SlamParams::default(), &RunOptions::default(), |_| {})?;
//! println!("{} templates, {} skipped", run.result.summary.counts.templates, run.skipped);
//! # Ok::<(), cogmap_io::IoError>(())
//! ```
#![deny(missing_docs)]

mod records;
mod run;

pub use records::link_record;
pub use run::{run_bag, BagRun, BagTopics, InputProblem, IoError, Progress, RunOptions, StampStats};
