//! The offline pipeline on a bag, as `cogmap run` feeds it: the reference a ROS run is compared with.
//!
//! [`run_bag`] pushes the camera, odometry and ground-truth messages of a bag, in bag order, into a
//! [`cogmap_slam::Pipeline`] and returns its [`RunResult`]. The end-to-end rostest runs it in-process
//! beside the four nodes on the same bag and asserts that both produce the same map.
use crate::topics::{Topics, OVERHEAD_POSE};
use cogmap_slam::{PipelineError, RunResult, SlamParams};
use std::path::{Path, PathBuf};

/// Why the offline run failed.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum OfflineError {
    /// The bag cannot be opened or read.
    #[error("bag {path}: {source}")]
    Bag {
        /// The bag.
        path: PathBuf,
        /// The reader's error.
        source: cogmap_bag::BagError,
    },
    /// The pipeline refused its parameters.
    #[error(transparent)]
    Pipeline(#[from] PipelineError),
    /// The bag → pipeline loop failed otherwise (a reader or worker thread died).
    #[error(transparent)]
    Io(cogmap_io::IoError),
}

impl From<cogmap_io::IoError> for OfflineError {
    fn from(e: cogmap_io::IoError) -> Self {
        match e {
            cogmap_io::IoError::Bag { path, source } => OfflineError::Bag { path, source },
            cogmap_io::IoError::Pipeline(p) => OfflineError::Pipeline(p),
            other => OfflineError::Io(other),
        }
    }
}

/// What [`run_bag`] returns: the run and the messages it had to skip.
#[derive(Debug)]
pub struct OfflineRun {
    /// The pipeline's result.
    pub result: RunResult,
    /// Messages that did not decode (or images the view stage refused).
    pub skipped: u64,
    /// The first of them, described with topic and stamp.
    pub first_skipped: Option<String>,
}

/// Runs the pipeline with `params` over the camera (`<root>/camera/image/compressed`), odometry
/// (`<root>/odom`) and ground-truth ([`OVERHEAD_POSE`]) messages of `bag`, in bag order: the loop of
/// `cogmap run` ([`cogmap_io::run_bag`]) with the nodes' topic names.
///
/// # Errors
/// [`OfflineError::Bag`] if the bag cannot be opened or is damaged; [`OfflineError::Pipeline`] for
/// invalid parameters.
pub fn run_bag(bag: &Path, params: SlamParams, topics: &Topics) -> Result<OfflineRun, OfflineError> {
    let options = cogmap_io::RunOptions {
        topics: cogmap_io::BagTopics {
            camera: format!("/{}", topics.camera_compressed()),
            odom: format!("/{}", topics.odom()),
            ground_truth: OVERHEAD_POSE.into(),
        },
        ..cogmap_io::RunOptions::default()
    };
    let run = cogmap_io::run_bag(bag, params, &options, |_| {})?;
    if let Some(source) = run.read_error {
        return Err(OfflineError::Bag { path: bag.into(), source });
    }
    Ok(OfflineRun { result: run.result, skipped: run.skipped, first_skipped: run.first_skipped })
}
