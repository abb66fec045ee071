//! # cogmap-msgs
//!
//! The ROS message types cogmap's nodes and bags use, generated at build time by rosrust from the
//! package's own `msg/` folder (package `cogmap`) and Debian's `/usr/share/*_msgs`, plus
//! [`convert`]: the one place where a message becomes a `cogmap-core` value and back.
//!
//! `cogmap::ViewTemplate` and `cogmap::TopologicalAction` have exactly OpenRatSLAM's fields, so
//! their MD5 sums equal `ratslam_ros`'s and either system's tools read the other's bags.
#![allow(missing_docs, clippy::all)]

rosrust::rosmsg_include!(
    cogmap / ViewTemplate,
    cogmap / TopologicalAction,
    cogmap / TopologicalNode,
    cogmap / TopologicalEdge,
    cogmap / TopologicalMap,
    cogmap / ExperienceCorrection,
    cogmap / MapCorrection,
    cogmap / ExperiencePhases,
    std_msgs / Header,
    sensor_msgs / CompressedImage,
    sensor_msgs / Image,
    nav_msgs / Odometry,
    nav_msgs / Path,
    geometry_msgs / PoseStamped,
    geometry_msgs / Pose2D,
    geometry_msgs / TransformStamped,
    visualization_msgs / Marker,
    visualization_msgs / MarkerArray,
    rosgraph_msgs / Clock,
    tf2_msgs / TFMessage
);

pub mod convert;

/// Re-exported so that users of the generated types need no direct rosrust dependency for them.
pub use rosrust::{Duration, Message, RosMsg, Time};

#[cfg(test)]
mod md5_tests {
    //! Each generated MD5 against the value ROS itself computes (`rosmsg md5 <type>` on Debian 12,
    //! ros_comm 1.15.15). An empty type would have d41d8cd98f00b204e9800998ecf8427e: a broken build.
    use super::*;
    use rosrust::Message;

    fn md5<T: Message>() -> String {
        T::md5sum()
    }

    #[test]
    fn md5_sums_equal_ros() {
        let table: &[(&str, String, &str)] = &[
            ("cogmap/ViewTemplate", md5::<cogmap::ViewTemplate>(), "a3978e682f73dc18ef3727352b92d92e"),
            ("cogmap/TopologicalAction", md5::<cogmap::TopologicalAction>(), "365d6e23e0fb90a477e21472cd2edf80"),
            ("cogmap/TopologicalMap", md5::<cogmap::TopologicalMap>(), "deefb2c5a22caaa16af4e1b64a821bdc"),
            ("sensor_msgs/CompressedImage", md5::<sensor_msgs::CompressedImage>(), "8f7a12909da2c9d3332d540a0977563f"),
            ("sensor_msgs/Image", md5::<sensor_msgs::Image>(), "060021388200f6f0f447d0fcd9c64743"),
            ("nav_msgs/Odometry", md5::<nav_msgs::Odometry>(), "cd5e73d190d741a2f92e81eda573aca7"),
            ("nav_msgs/Path", md5::<nav_msgs::Path>(), "6227e2b7e9cce15051f669a5e197bbf7"),
            ("geometry_msgs/PoseStamped", md5::<geometry_msgs::PoseStamped>(), "d3812c3cbc69362b77dc0b19b345f8f5"),
            (
                "visualization_msgs/MarkerArray",
                md5::<visualization_msgs::MarkerArray>(),
                "d155b9ce5188fbaf89745847fd5882d7",
            ),
            ("rosgraph_msgs/Clock", md5::<rosgraph_msgs::Clock>(), "a9c97c1d230cfc112e270351a944ee47"),
            ("tf2_msgs/TFMessage", md5::<tf2_msgs::TFMessage>(), "94810edda583a504dfda3829e70d7eec"),
            ("std_msgs/Header", md5::<std_msgs::Header>(), "2176decaecbce78abc3b96ef049fabed"),
        ];
        for (name, got, want) in table {
            assert_eq!(got, want, "MD5 of {name}");
        }
        assert_ne!(md5::<cogmap::MapCorrection>(), "d41d8cd98f00b204e9800998ecf8427e");
    }
}
