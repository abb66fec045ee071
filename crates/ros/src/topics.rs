//! Every topic name and queue size of the cogmap nodes (cartographer's `node_constants.h`).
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

/// Queue size of every subscription: `0` = unbounded. rosrust drops the **oldest** message when a
/// bounded queue overflows, so a bounded input queue would lose data silently at full-speed replay.
pub const INPUT_QUEUE: usize = 0;

/// Queue size of every publisher: `0` = unbounded (rosrust's publisher queue also drops the oldest).
/// The replayer bounds what is in flight itself (see the `cogmap-replayer` docs).
pub const OUTPUT_QUEUE: usize = 0;

/// The default topic root (the iRat's, as in the 2011 bag).
pub const DEFAULT_ROOT: &str = "irat_red";

/// Ground-truth pose from the overhead camera (global; evaluation only).
pub const OVERHEAD_POSE: &str = "/overhead/pose";
/// Simulated time, published by the replayer.
pub const CLOCK: &str = "/clock";
/// Transforms (`map → base_link` from the experience map).
pub const TF: &str = "/tf";

/// Fixed frame of everything the experience map publishes.
pub const MAP_FRAME: &str = "map";
/// The robot's frame.
pub const BASE_FRAME: &str = "base_link";

/// The topic names under one topic root.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Topics {
    root: String,
}

impl Topics {
    /// Topics under `root` (leading and trailing `/` are dropped, so names stay relative).
    pub fn new(root: &str) -> Self {
        Topics { root: root.trim_matches('/').to_string() }
    }

    /// Topics under the node's `~topic_root` parameter (default [`DEFAULT_ROOT`]).
    ///
    /// # Errors
    /// [`crate::params::ParamError`] if the parameter exists and is not a string.
    pub fn from_param() -> Result<Self, crate::params::ParamError> {
        let root: String = crate::params::get_or("~topic_root", DEFAULT_ROOT.to_string())?;
        Ok(Self::new(&root))
    }

    /// The topic root, without slashes.
    pub fn root(&self) -> &str {
        &self.root
    }

    fn under(&self, rest: &str) -> String {
        if self.root.is_empty() {
            rest.to_string()
        } else {
            format!("{}/{rest}", self.root)
        }
    }

    /// `sensor_msgs/CompressedImage` from the camera.
    pub fn camera_compressed(&self) -> String {
        self.under("camera/image/compressed")
    }
    /// `sensor_msgs/Image` from the camera (raw images, when `~image_transport` is `raw`).
    pub fn camera_raw(&self) -> String {
        self.under("camera/image")
    }
    /// `nav_msgs/Odometry` of the robot.
    pub fn odom(&self) -> String {
        self.under("odom")
    }
    /// `cogmap/ViewTemplate`, one per image.
    pub fn template(&self) -> String {
        self.under("LocalView/Template")
    }
    /// `sensor_msgs/Image`: current view beside its matched template (viewer).
    pub fn template_image(&self) -> String {
        self.under("LocalView/TemplateImage")
    }
    /// `cogmap/TopologicalAction` from the attractor network.
    pub fn action(&self) -> String {
        self.under("Attractor/TopologicalAction")
    }
    /// `sensor_msgs/Image` of the HD ring's activity (viewer).
    pub fn hd_activity(&self) -> String {
        self.under("Attractor/HdActivity")
    }
    /// `sensor_msgs/Image` of the grid torus's activity (viewer).
    pub fn grid_activity(&self) -> String {
        self.under("Attractor/GridActivity")
    }
    /// `cogmap/ExperiencePhases`: the stored phases after every correction and at the end.
    pub fn phases(&self) -> String {
        self.under("Attractor/Phases")
    }
    /// `cogmap/TopologicalMap`: the experience map (OpenRatSLAM's fields).
    pub fn map(&self) -> String {
        self.under("ExperienceMap/Map")
    }
    /// `visualization_msgs/MarkerArray`: experiences, links, loop closures, robot.
    pub fn map_marker(&self) -> String {
        self.under("ExperienceMap/MapMarker")
    }
    /// `geometry_msgs/PoseStamped`: the robot in the map.
    pub fn robot_pose(&self) -> String {
        self.under("ExperienceMap/RobotPose")
    }
    /// `nav_msgs/Path`: the robot's path through the map.
    pub fn path(&self) -> String {
        self.under("ExperienceMap/Path")
    }
    /// `cogmap/MapCorrection`: after every optimisation (and after every CREATE_EDGE).
    pub fn correction(&self) -> String {
        self.under("ExperienceMap/Correction")
    }
    /// `std_msgs/Header`, latched, once per start of the experience map: `seq` = its experiences,
    /// `stamp` = its last applied action (0 = none); the attractor answers with what came after
    /// (see [`crate::restart`]).
    pub fn map_sync(&self) -> String {
        self.under("ExperienceMap/Sync")
    }
    /// `std_msgs/Header`: the attractor's answer to a map sync, sent after the replayed actions:
    /// `seq` = actions sent again, `stamp` = its last emitted action (0 = none).
    pub fn attractor_sync(&self) -> String {
        self.under("Attractor/Sync")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_follow_design_section_2() {
        let t = Topics::new("irat_red");
        assert_eq!(t.camera_compressed(), "irat_red/camera/image/compressed");
        assert_eq!(t.odom(), "irat_red/odom");
        assert_eq!(t.action(), "irat_red/Attractor/TopologicalAction");
        assert_eq!(t.correction(), "irat_red/ExperienceMap/Correction");
        assert_eq!(t.map_marker(), "irat_red/ExperienceMap/MapMarker");
        assert_eq!(Topics::new("").odom(), "odom");
    }
}
