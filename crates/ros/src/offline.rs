//! The offline pipeline on a bag, as `cogmap run` feeds it: the reference a ROS run is compared with.
//!
//! [`run_bag`] pushes the camera, odometry and ground-truth messages of a bag, in bag order, into a
//! [`cogmap_slam::Pipeline`] and returns its [`RunResult`]. The end-to-end rostest runs it in-process
//! beside the four nodes on the same bag and asserts that both produce the same map.
use crate::topics::{Topics, OVERHEAD_POSE};
use cogmap_bag::BagReader;
use cogmap_msgs::{convert, geometry_msgs, nav_msgs, sensor_msgs};
use cogmap_slam::{Pipeline, PipelineError, RunResult, SlamParams};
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
/// (`<root>/odom`) and ground-truth ([`OVERHEAD_POSE`]) messages of `bag`, in bag order.
///
/// # Errors
/// [`OfflineError::Bag`] if the bag cannot be opened or is damaged; [`OfflineError::Pipeline`] for
/// invalid parameters.
pub fn run_bag(bag: &Path, params: SlamParams, topics: &Topics) -> Result<OfflineRun, OfflineError> {
    let bag_err = |source| OfflineError::Bag { path: bag.to_path_buf(), source };
    let reader = BagReader::open(bag).map_err(bag_err)?;
    let info = reader.info();
    let (camera, odom) = (format!("/{}", topics.camera_compressed()), format!("/{}", topics.odom()));
    let wanted = [camera.as_str(), odom.as_str(), OVERHEAD_POSE];
    let mut pipeline = Pipeline::new(params)?.with_span(info.start, info.end);
    let (mut skipped, mut first_skipped) = (0u64, None::<String>);
    let mut note = |e: String| {
        skipped += 1;
        first_skipped.get_or_insert(e);
    };
    for m in reader.messages(&wanted) {
        let m = m.map_err(bag_err)?;
        let topic = &*m.topic;
        if topic == camera {
            match m.decode::<sensor_msgs::CompressedImage>() {
                Ok(img) => {
                    let stamp = convert::stamp_from_ros(img.header.stamp);
                    if let Err(e) = pipeline.push_compressed_image(stamp, &img.format, &img.data) {
                        note(format!("{topic} at {stamp}: {e}"));
                    }
                }
                Err(e) => note(format!("{topic} at {}: {e}", m.time)),
            }
        } else if topic == odom {
            match m.decode::<nav_msgs::Odometry>() {
                Ok(o) => pipeline.push_odometry(convert::odometry(&o)),
                Err(e) => note(format!("{topic} at {}: {e}", m.time)),
            }
        } else if topic == OVERHEAD_POSE {
            match m.decode::<geometry_msgs::PoseStamped>() {
                Ok(p) => {
                    pipeline.push_ground_truth(convert::stamp_from_ros(p.header.stamp), convert::pose_from_msg(&p.pose))
                }
                Err(e) => note(format!("{topic} at {}: {e}", m.time)),
            }
        }
    }
    Ok(OfflineRun { result: pipeline.finish(), skipped, first_skipped })
}
