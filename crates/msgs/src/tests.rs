//! The generated facts against ROS's own: MD5 sums as `rosmsg md5 <type>` prints them on Debian 12
//! (ros_comm 1.15.15), the vendored definitions against Debian's packages, and the serialisation.
use super::*;
use std::path::Path;

#[path = "../../../tests/tools/policy.rs"]
mod policy;

fn md5_table() -> Vec<(&'static str, &'static str, &'static str)> {
    macro_rules! row {
        ($t:ty, $want:expr) => {
            (<$t as RosMessage>::TYPE, <$t as RosMessage>::MD5, $want)
        };
    }
    vec![
        row!(cogmap::ViewTemplate, "a3978e682f73dc18ef3727352b92d92e"),
        row!(cogmap::TopologicalAction, "365d6e23e0fb90a477e21472cd2edf80"),
        row!(cogmap::TopologicalMap, "deefb2c5a22caaa16af4e1b64a821bdc"),
        row!(geometry_msgs::Point, "4a842b65f413084dc2b10fb484ea7f17"),
        row!(geometry_msgs::Pose, "e45d45a5a1ce597b249e23fb30fc871f"),
        row!(geometry_msgs::Pose2D, "938fa65709584ad8e77d238529be13b8"),
        row!(geometry_msgs::PoseStamped, "d3812c3cbc69362b77dc0b19b345f8f5"),
        row!(geometry_msgs::PoseWithCovariance, "c23e848cf1b7533a8d7c259073a97e6f"),
        row!(geometry_msgs::Quaternion, "a779879fadf0160734f906b8c19c7004"),
        row!(geometry_msgs::Transform, "ac9eff44abf714214112b05d54a3cf9b"),
        row!(geometry_msgs::TransformStamped, "b5764a33bfeb3588febc2682852579b0"),
        row!(geometry_msgs::Twist, "9f195f881246fdfa2798d1d3eebca84a"),
        row!(geometry_msgs::TwistWithCovariance, "1fe8a28e6890a4cc3ae4c3ca5c7d82e6"),
        row!(geometry_msgs::Vector3, "4a842b65f413084dc2b10fb484ea7f17"),
        row!(nav_msgs::Odometry, "cd5e73d190d741a2f92e81eda573aca7"),
        row!(nav_msgs::Path, "6227e2b7e9cce15051f669a5e197bbf7"),
        row!(rosgraph_msgs::Clock, "a9c97c1d230cfc112e270351a944ee47"),
        row!(rosgraph_msgs::Log, "acffd30cd6b6de30f120938c17c593fb"),
        row!(sensor_msgs::CompressedImage, "8f7a12909da2c9d3332d540a0977563f"),
        row!(sensor_msgs::Image, "060021388200f6f0f447d0fcd9c64743"),
        row!(std_msgs::ColorRGBA, "a29a96539573343b1310c73607334b00"),
        row!(std_msgs::Header, "2176decaecbce78abc3b96ef049fabed"),
        row!(tf2_msgs::TFMessage, "94810edda583a504dfda3829e70d7eec"),
        row!(visualization_msgs::Marker, "4048c9de2a16f4ae8e0538085ebf1b97"),
        row!(visualization_msgs::MarkerArray, "d155b9ce5188fbaf89745847fd5882d7"),
    ]
}

#[test]
fn md5_sums_equal_ros() {
    for (name, got, want) in md5_table() {
        assert_eq!(got, want, "MD5 of {name}");
    }
    for got in [cogmap::MapCorrection::MD5, cogmap::ExperiencePhases::MD5, cogmap::TopologicalNode::MD5] {
        assert_ne!(got, "d41d8cd98f00b204e9800998ecf8427e", "an empty definition: a broken build");
    }
}

/// Debian's message packages define every vendored message exactly as `crates/msgs/ros/` does. A missing
/// package fails the test unless `COGMAP_SKIP_ROS_TOOLS=1` (the policy: `tests/tools/policy.rs`).
#[test]
fn vendored_definitions_equal_debians() {
    let share = std::env::var("COGMAP_ROS_SHARE").unwrap_or_else(|_| "/usr/share".into());
    let vendored = Path::new(env!("CARGO_MANIFEST_DIR")).join("ros");
    let mut compared = 0;
    for pkg in std::fs::read_dir(&vendored).expect("crates/msgs/ros") {
        let pkg = pkg.expect("entry").path();
        let Some(name) = pkg.file_name().and_then(|n| n.to_str()).map(str::to_string) else { continue };
        if !pkg.join("msg").is_dir() || name == "rosgraph_msgs" {
            continue; // Debian ships rosgraph_msgs for Python only: checked by its MD5 above.
        }
        let debian = Path::new(&share).join(&name).join("msg");
        let tool =
            format!("Debian's {name} message package ({}, ros-{}-dev)", debian.display(), name.replace('_', "-"));
        if !policy::available(&tool, policy::ROS_TOOLS, debian.is_dir()) {
            continue;
        }
        for f in std::fs::read_dir(pkg.join("msg")).expect("msg dir") {
            let f = f.expect("entry").path();
            let ours = std::fs::read(&f).expect("read vendored msg");
            let file = f.file_name().expect("name");
            let theirs =
                std::fs::read(debian.join(file)).unwrap_or_else(|e| panic!("{}: {e}", debian.join(file).display()));
            assert!(ours == theirs, "{} differs from Debian's {}", f.display(), debian.join(file).display());
            compared += 1;
        }
    }
    assert!(compared >= 20 || policy::skip_requested(policy::ROS_TOOLS), "only {compared} definitions compared");
}

#[test]
fn definitions_list_dependencies_depth_first() {
    let d = nav_msgs::Odometry::DEFINITION;
    let sections: Vec<&str> = d.split("\nMSG: ").skip(1).map(|s| s.lines().next().unwrap_or("")).collect();
    assert_eq!(
        sections,
        [
            "std_msgs/Header",
            "geometry_msgs/PoseWithCovariance",
            "geometry_msgs/Pose",
            "geometry_msgs/Point",
            "geometry_msgs/Quaternion",
            "geometry_msgs/TwistWithCovariance",
            "geometry_msgs/Twist",
            "geometry_msgs/Vector3"
        ]
    );
    assert!(d.ends_with("float64 z\n") || d.ends_with('\n'));
}

#[test]
fn serialisation_is_ros1() {
    let mut m = sensor_msgs::CompressedImage::default();
    m.header = std_msgs::Header { seq: 7, stamp: Time { sec: 1, nsec: 2 }, frame_id: "cam".into() };
    m.format = "jpeg".into();
    m.data = vec![0xff, 0xd8, 9];
    let b = m.encode();
    let want: Vec<u8> = [
        &7u32.to_le_bytes()[..],
        &1u32.to_le_bytes(),
        &2u32.to_le_bytes(),
        &3u32.to_le_bytes(),
        b"cam",
        &4u32.to_le_bytes(),
        b"jpeg",
        &3u32.to_le_bytes(),
        &[0xff, 0xd8, 9],
    ]
    .concat();
    assert_eq!(b, want);
    assert_eq!(sensor_msgs::CompressedImage::decode(&b), Ok(m));
    let short = sensor_msgs::CompressedImage::decode(&b[..b.len() - 1]).expect_err("short");
    assert!(short.0.contains("sensor_msgs/CompressedImage"), "{short}");
    let mut long = b.clone();
    long.push(0);
    assert!(sensor_msgs::CompressedImage::decode(&long).is_err());
    let o = nav_msgs::Odometry::default();
    assert_eq!(o.encode().len(), 4 + 8 + 4 + 4 + 7 * 8 + 36 * 8 + 6 * 8 + 36 * 8);
    assert_eq!(visualization_msgs::Marker::SPHERE_LIST, 7);
}
