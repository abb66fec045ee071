//! Sample bags with cogmap's real message types, shared by the integration tests.
#![allow(dead_code, unused_macros, unused_imports)]
use cogmap_bag::{BagWriter, Compression, Stamp};
use cogmap_msgs::convert::header;
use cogmap_msgs::{cogmap, geometry_msgs, nav_msgs, sensor_msgs};
use std::path::Path;

#[path = "../../../../tests/tools/policy.rs"]
pub mod policy;

/// One test per compression: `for_each_compression!(check => a, b, c)` makes the tests `a` (none), `b` (bz2)
/// and `c` (lz4), each calling `check(compression)`.
macro_rules! for_each_compression {
    ($check:ident => $none:ident, $bz2:ident, $lz4:ident) => {
        #[test]
        fn $none() {
            $check(cogmap_bag::Compression::None);
        }
        #[test]
        fn $bz2() {
            $check(cogmap_bag::Compression::Bz2);
        }
        #[test]
        fn $lz4() {
            $check(cogmap_bag::Compression::Lz4);
        }
    };
}
pub(crate) use for_each_compression;

pub const IMAGE: &str = "/irat_red/camera/image/compressed";
pub const ODOM: &str = "/irat_red/odom";
pub const POSE: &str = "/overhead/pose";
pub const VIEW: &str = "/irat_red/view_template";

/// 1322458898 s: the start of the iRat 2011 bag.
pub const T0: i64 = 1_322_458_898_000_000_000;

pub fn image(stamp: Stamp, n: usize, seed: u8) -> sensor_msgs::CompressedImage {
    let mut data: Vec<u8> = (0..n).map(|i| (i as u8).wrapping_mul(31).wrapping_add(seed)).collect();
    if n >= 2 {
        data[0] = 0xFF;
        data[1] = 0xD8; // a JPEG's SOI
    }
    sensor_msgs::CompressedImage { header: header(stamp, "camera"), format: "jpeg".into(), data }
}

pub fn odom(stamp: Stamp, v: f64, w: f64) -> nav_msgs::Odometry {
    let mut o =
        nav_msgs::Odometry { header: header(stamp, "odom"), child_frame_id: "base_link".into(), ..Default::default() };
    o.twist.twist.linear.x = v;
    o.twist.twist.angular.z = w;
    o.pose.covariance[0] = 0.01;
    o
}

pub fn pose(stamp: Stamp, x: f64, y: f64) -> geometry_msgs::PoseStamped {
    let mut p = geometry_msgs::PoseStamped { header: header(stamp, "map"), ..Default::default() };
    p.pose.position.x = x;
    p.pose.position.y = y;
    p.pose.orientation.w = 1.0;
    p
}

pub fn view(stamp: Stamp, id: u32) -> cogmap::ViewTemplate {
    cogmap::ViewTemplate { header: header(stamp, ""), current_id: id, relative_rad: 0.25 * f64::from(id) }
}

/// What was written: topic, time and serialised bytes, in write order.
pub type Written = Vec<(String, i64, Vec<u8>)>;

/// Writes `seconds` of iRat-like data: images at 10 Hz (`image_bytes` each), odometry at 20 Hz, overhead pose
/// at 10 Hz and a view template per image. Header stamps equal bag times.
pub fn write_irat_like(
    path: &Path,
    compression: Compression,
    threshold: usize,
    seconds: u32,
    image_bytes: usize,
) -> Written {
    let mut w = BagWriter::create(path, compression).expect("create").with_chunk_threshold(threshold);
    let ci = w.add_connection::<sensor_msgs::CompressedImage>(IMAGE).expect("conn");
    let co = w.add_connection::<nav_msgs::Odometry>(ODOM).expect("conn");
    let cp = w.add_connection::<geometry_msgs::PoseStamped>(POSE).expect("conn");
    let cv = w.add_connection::<cogmap::ViewTemplate>(VIEW).expect("conn");
    let mut out = Vec::new();
    let ms = 1_000_000;
    for k in 0..(seconds as i64 * 20) {
        let t = Stamp(T0 + k * 50 * ms);
        let o = odom(t, 0.1 + 0.001 * k as f64, 0.01 * (k % 7) as f64);
        w.write(co, t, &o).expect("write");
        out.push((ODOM.to_string(), t.nanos(), cogmap_msgs::RosMessage::encode(&o)));
        if k % 2 == 0 {
            let ti = Stamp(t.nanos() + 3 * ms);
            let im = image(ti, image_bytes, k as u8);
            w.write(ci, ti, &im).expect("write");
            out.push((IMAGE.to_string(), ti.nanos(), cogmap_msgs::RosMessage::encode(&im)));
            let p = pose(ti, 0.01 * k as f64, -0.02 * k as f64);
            w.write(cp, ti, &p).expect("write");
            out.push((POSE.to_string(), ti.nanos(), cogmap_msgs::RosMessage::encode(&p)));
            let tv = Stamp(ti.nanos() + 20 * ms);
            let v = view(tv, (k / 2) as u32);
            w.write(cv, tv, &v).expect("write");
            out.push((VIEW.to_string(), tv.nanos(), cogmap_msgs::RosMessage::encode(&v)));
        }
    }
    let s = w.finish().expect("finish");
    assert_eq!(s.messages as usize, out.len());
    out
}

/// The written messages sorted as the reader must return them: by time, ties in write order.
pub fn time_sorted(mut w: Written) -> Written {
    w.sort_by_key(|m| m.1);
    w
}

pub fn python() -> Option<&'static str> {
    let p = "/usr/bin/python3";
    let ok = std::process::Command::new(p)
        .args(["-c", "import rosbag"])
        .output()
        .map(|o| o.status.success())
        .unwrap_or(false);
    policy::available("/usr/bin/python3 with ROS's rosbag module (python3-rosbag)", policy::ROS_TOOLS, ok).then_some(p)
}
