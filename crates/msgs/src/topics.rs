//! Every topic and frame name of cogmap, in one place: the nodes (through `cogmap_ros::topics`), the
//! simulator that writes the bag, the offline runner and the command that read it.
//!
//! Robot topics hang under a topic root (`~topic_root`, default `irat_red`, as in the iRat bag and
//! OpenRatSLAM) and are *relative* names, so `<group ns="…">` and remapping work as in any ROS
//! package. Ground truth, `/clock` and `/tf` are global.
//!
//! ```
//! use cogmap_msgs::topics::Topics;
//! let t = Topics::new("irat_red");
//! assert_eq!(t.template(), "irat_red/LocalView/Template");
//! assert_eq!(Topics::new("/robot/").odom(), "robot/odom");
//! ```

/// The default topic root (the iRat's, as in the 2011 bag).
pub const DEFAULT_ROOT: &str = "irat_red";

/// Ground-truth pose from the overhead camera (global; evaluation only).
pub const OVERHEAD_POSE: &str = "/overhead/pose";
/// The overhead camera's images (global; the simulator can write them).
pub const OVERHEAD_IMAGE: &str = "/overhead/camera/image/compressed";

/// The iRat bag's camera topic: `/` + [`Topics::camera_compressed`] under [`DEFAULT_ROOT`] (a test holds
/// the absolute names below to the builder's).
pub const IRAT_CAMERA: &str = "/irat_red/camera/image/compressed";
/// The iRat bag's odometry: [`Topics::odom`] under [`DEFAULT_ROOT`].
pub const IRAT_ODOM: &str = "/irat_red/odom";
/// cogmap's experience map under [`DEFAULT_ROOT`] ([`Topics::map`]).
pub const IRAT_MAP: &str = "/irat_red/ExperienceMap/Map";
/// cogmap's corrections under [`DEFAULT_ROOT`] ([`Topics::correction`]).
pub const IRAT_CORRECTION: &str = "/irat_red/ExperienceMap/Correction";
/// cogmap's actions under [`DEFAULT_ROOT`] ([`Topics::action`]).
pub const IRAT_ACTION: &str = "/irat_red/Attractor/TopologicalAction";
/// cogmap's stored phases under [`DEFAULT_ROOT`] ([`Topics::phases`]).
pub const IRAT_PHASES: &str = "/irat_red/Attractor/Phases";
/// OpenRatSLAM's actions (`ratslam_ros`, iRat configuration).
pub const RATSLAM_ACTION: &str = "/irat_red/PoseCell/TopologicalAction";
/// `frame_id` of the onboard camera images (the real bag's is unknown).
pub const CAMERA_FRAME: &str = "irat_red/camera";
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
    /// (see `cogmap_ros::restart`).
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

    #[test]
    fn the_absolute_irat_names_are_the_builders_names_under_the_default_root() {
        let t = Topics::new(DEFAULT_ROOT);
        let abs = |s: String| format!("/{s}");
        assert_eq!(IRAT_CAMERA, abs(t.camera_compressed()));
        assert_eq!(IRAT_ODOM, abs(t.odom()));
        assert_eq!(IRAT_MAP, abs(t.map()));
        assert_eq!(IRAT_CORRECTION, abs(t.correction()));
        assert_eq!(IRAT_ACTION, abs(t.action()));
        assert_eq!(IRAT_PHASES, abs(t.phases()));
        assert_eq!(CAMERA_FRAME, format!("{DEFAULT_ROOT}/camera"));
    }
}
