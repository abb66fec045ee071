//! Lays `msg/*.msg` out the way rosrust wants (`<dir>/cogmap/msg/X.msg`) in `OUT_DIR` and points
//! `ROSRUST_MSG_PATH` at it and at Debian's `/usr/share/<pkg>` message folders.
use std::{env, fs, path::PathBuf};

const STANDARD: &[&str] =
    &["std_msgs", "geometry_msgs", "sensor_msgs", "nav_msgs", "visualization_msgs", "tf2_msgs", "actionlib_msgs"];

fn main() {
    let manifest = PathBuf::from(env::var("CARGO_MANIFEST_DIR").expect("cargo sets CARGO_MANIFEST_DIR"));
    let src = manifest.join("../../msg");
    let out = PathBuf::from(env::var("OUT_DIR").expect("cargo sets OUT_DIR"));
    let dest = out.join("msgpath/cogmap/msg");
    fs::create_dir_all(&dest).expect("create OUT_DIR/msgpath/cogmap/msg");
    let entries = fs::read_dir(&src).unwrap_or_else(|e| panic!("cannot read {}: {e}", src.display()));
    for entry in entries {
        let path = entry.expect("read msg/ entry").path();
        if path.extension().is_some_and(|e| e == "msg") {
            let name = path.file_name().expect("file name");
            fs::copy(&path, dest.join(name)).unwrap_or_else(|e| panic!("copy {}: {e}", path.display()));
            println!("cargo:rerun-if-changed={}", path.display());
        }
    }
    println!("cargo:rerun-if-changed={}", src.display());
    let share = env::var("COGMAP_ROS_SHARE").unwrap_or_else(|_| "/usr/share".into());
    println!("cargo:rerun-if-env-changed=COGMAP_ROS_SHARE");
    let mut paths = vec![out.join("msgpath").display().to_string()];
    for pkg in STANDARD {
        let dir = PathBuf::from(&share).join(pkg);
        if !dir.join("msg").is_dir() {
            panic!(
                "{}/msg not found: install Debian's ROS message packages first (scripts/install-deps)",
                dir.display()
            );
        }
        paths.push(dir.display().to_string());
    }
    println!("cargo:rustc-env=ROSRUST_MSG_PATH={}", paths.join(":"));
}
