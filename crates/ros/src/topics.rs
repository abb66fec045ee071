//! Every topic name and queue size of the cogmap nodes (cartographer's `node_constants.h`). The names
//! are `cogmap_msgs::topics` (re-exported here), the one place the simulator, the offline runner and
//! the command take them from too.
//!
//! Robot topics hang under a topic root (`~topic_root`, default `irat_red`, as in the iRat bag and
//! OpenRatSLAM) and are *relative* names, so `<group ns="…">` and remapping work as in any ROS
//! package. Ground truth, `/clock` and `/tf` are global.
//!
//! ```
//! use cogmap_ros::topics::Topics;
//! let t = Topics::new("irat_red");
//! assert_eq!(t.template(), "irat_red/LocalView/Template");
//! assert_eq!(Topics::new("/robot/").odom(), "robot/odom");
//! ```
pub use cogmap_msgs::topics::*;

/// Queue size of every subscription: `0` = unbounded. rosrust drops the **oldest** message when a
/// bounded queue overflows, so a bounded input queue would lose data silently at full-speed replay.
pub const INPUT_QUEUE: usize = 0;

/// Queue size of every publisher: `0` = unbounded (rosrust's publisher queue also drops the oldest).
/// The replayer bounds what is in flight itself (see the `cogmap-replayer` docs).
pub const OUTPUT_QUEUE: usize = 0;

/// Topics under the node's `~topic_root` parameter (default [`DEFAULT_ROOT`]).
///
/// # Errors
/// [`crate::params::ParamError`] if the parameter exists and is not a string.
pub fn from_param() -> Result<Topics, crate::params::ParamError> {
    let root: String = crate::params::get_or("~topic_root", DEFAULT_ROOT.to_string())?;
    Ok(Topics::new(&root))
}
