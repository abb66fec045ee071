//! Bad input to the bag runner: every class is either refused and counted or listed as an input problem,
//! never used silently; a truncated bag still gives the run of every message before the damage.
#![allow(clippy::unwrap_used)] // tests on bags they make themselves

use cogmap_bag::{BagReader, BagWriter, Compression, Stamp};
use cogmap_msgs::{convert, geometry_msgs, nav_msgs, sensor_msgs};
use cogmap_offline::{run_bag, BagRun, RunOptions};
use cogmap_pipeline::SlamParams;
use cogmap_sim::{CAMERA_TOPIC, ODOM_TOPIC, POSE_TOPIC};
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

/// One message of the base bag, typed.
enum Msg {
    Camera(sensor_msgs::CompressedImage),
    Odom(Box<nav_msgs::Odometry>),
    Pose(geometry_msgs::PoseStamped),
}

/// A 20 s synthetic bag, made once per test binary.
fn base() -> &'static Path {
    static BASE: OnceLock<(tempfile::TempDir, PathBuf)> = OnceLock::new();
    let (_, path) = BASE.get_or_init(|| {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("base.bag");
        let config = cogmap_sim::SimConfig { duration_s: 20.0, seed: 3, ..cogmap_sim::SimConfig::default() };
        cogmap_sim::simulate(&config, &path, |_, _| {}).unwrap();
        (dir, path)
    });
    path
}

/// The base bag rewritten through `edit` (which may change a message, its bag time, or drop it).
fn rewrite(dir: &Path, name: &str, mut edit: impl FnMut(&mut Msg, &mut Stamp) -> bool) -> PathBuf {
    let path = dir.join(name);
    let reader = BagReader::open(base()).unwrap();
    let mut w = BagWriter::create(&path, Compression::None).unwrap();
    let cam = w.add_connection::<sensor_msgs::CompressedImage>(CAMERA_TOPIC).unwrap();
    let odo = w.add_connection::<nav_msgs::Odometry>(ODOM_TOPIC).unwrap();
    let gt = w.add_connection::<geometry_msgs::PoseStamped>(POSE_TOPIC).unwrap();
    for m in reader.messages(&[CAMERA_TOPIC, ODOM_TOPIC, POSE_TOPIC]) {
        let m = m.unwrap();
        let mut time = m.time;
        let mut msg = match &*m.topic {
            CAMERA_TOPIC => Msg::Camera(m.decode().unwrap()),
            ODOM_TOPIC => Msg::Odom(Box::new(m.decode().unwrap())),
            _ => Msg::Pose(m.decode().unwrap()),
        };
        if !edit(&mut msg, &mut time) {
            continue;
        }
        match &msg {
            Msg::Camera(c) => w.write(cam, time, c).unwrap(),
            Msg::Odom(o) => w.write(odo, time, &**o).unwrap(),
            Msg::Pose(p) => w.write(gt, time, p).unwrap(),
        }
    }
    w.finish().unwrap();
    path
}

fn run(path: &Path, workers: usize) -> BagRun {
    run_bag(path, SlamParams::default(), &RunOptions { workers, ..RunOptions::default() }, |_| {}).unwrap()
}

fn problems(r: &BagRun) -> String {
    r.problems.iter().map(|p| format!("{p}\n")).collect()
}

#[test]
fn a_sound_bag_has_no_problems() {
    let r = run(base(), 2);
    assert!(r.problems.is_empty(), "{}", problems(&r));
    assert!(r.read_error.is_none());
    assert!(r.camera.count > 300 && r.odometry.count > 300, "{:?} {:?}", r.camera, r.odometry);
    assert_eq!((r.camera.zero, r.camera.backwards, r.odometry.zero, r.odometry.backwards), (0, 0, 0, 0));
}

#[test]
fn missing_camera_or_odometry_is_a_problem() {
    let dir = tempfile::tempdir().unwrap();
    let no_cam = rewrite(dir.path(), "no_cam.bag", |m, _| !matches!(m, Msg::Camera(_)));
    let r = run(&no_cam, 2);
    assert_eq!(problems(&r), format!("no camera messages: the bag has nothing on {CAMERA_TOPIC}\n"));
    let no_odom = rewrite(dir.path(), "no_odom.bag", |m, _| !matches!(m, Msg::Odom(_)));
    let r = run(&no_odom, 0);
    assert!(
        problems(&r).starts_with(&format!("no odometry messages: the bag has nothing on {ODOM_TOPIC}")),
        "{}",
        problems(&r)
    );
}

#[test]
fn a_camera_clock_1000_s_ahead_is_a_problem() {
    let dir = tempfile::tempdir().unwrap();
    let shifted = rewrite(dir.path(), "shifted.bag", |m, _| {
        if let Msg::Camera(c) = m {
            c.header.stamp.sec += 1000;
        }
        true
    });
    let r = run(&shifted, 2);
    let p = problems(&r);
    assert!(p.contains("is 1000.000 s ahead of the odometry clock"), "{p}");
    // `cogmap bag check` says so too.
    let report = cogmap_bag::check::check_path(&shifted, &cogmap_bag::check::CheckParams::default()).unwrap();
    let errors = report.errors().join("\n");
    assert!(errors.contains(&format!("{CAMERA_TOPIC}: header-stamp clock runs 1000.000 s ahead")), "{errors}");
    assert!(cogmap_bag::check::check_path(base(), &Default::default()).unwrap().is_ok());
}

#[test]
fn zero_and_reversed_stamps_are_problems() {
    let dir = tempfile::tempdir().unwrap();
    let zero = rewrite(dir.path(), "zero.bag", |m, _| {
        if let Msg::Odom(o) = m {
            o.header.stamp = convert::stamp_to_ros(Stamp(0));
        }
        true
    });
    let r = run(&zero, 2);
    let p = problems(&r);
    assert!(p.contains(&format!("{ODOM_TOPIC}: {n} of {n} header stamps are 0", n = r.odometry.count)), "{p}");
    assert!(p.contains("odometry samples rejected"), "{p}");
    let mut k = 0i64;
    let reversed = rewrite(dir.path(), "reversed.bag", |m, _| {
        if let Msg::Odom(o) = m {
            k += 1;
            o.header.stamp = convert::stamp_to_ros(Stamp::from_secs_f64(1000.0 - 0.05 * k as f64));
        }
        true
    });
    let r = run(&reversed, 0);
    let p = problems(&r);
    assert_eq!(r.odometry.backwards, r.odometry.count - 1);
    assert!(p.contains(&format!("{} of {} header stamps go backwards", r.odometry.count - 1, r.odometry.count)), "{p}");
}

#[test]
fn odometry_at_1e300_m_per_s_is_rejected_and_the_map_stays_finite() {
    let dir = tempfile::tempdir().unwrap();
    let mut k = 0;
    let fast = rewrite(dir.path(), "fast.bag", |m, _| {
        if let Msg::Odom(o) = m {
            k += 1;
            if k % 10 == 0 {
                o.twist.twist.linear.x = 1e300;
            }
        }
        true
    });
    let r = run(&fast, 2);
    let odo = r.result.summary.attractor.odometry;
    assert_eq!(odo.rejected, odo.received / 10, "{odo:?}");
    assert_eq!(r.result.summary.map.odometry.rejected, odo.rejected);
    let far = r.result.record.experiences.iter().map(|e| e.pose.x.abs().max(e.pose.y.abs())).fold(0.0, f64::max);
    assert!(far < 10.0, "an experience {far} m away");
    assert!(problems(&r).contains("odometry samples rejected"), "{}", problems(&r));
}

#[test]
fn truncated_and_garbage_jpegs_are_dropped_and_counted() {
    let dir = tempfile::tempdir().unwrap();
    let halves = rewrite(dir.path(), "halves.bag", |m, _| {
        if let Msg::Camera(c) = m {
            c.data.truncate(c.data.len() / 2);
        }
        true
    });
    let r = run(&halves, 2);
    let c = r.result.summary.counts;
    assert_eq!((c.images_skipped, c.templates), (c.images, 0), "{c:?}");
    let p = problems(&r);
    assert!(p.contains(&format!("{n} of {n} images not used", n = c.images)) && p.contains("truncated"), "{p}");
    // Valid headers, garbage entropy data: everything after the start of scan replaced, EOI kept.
    let mut seed = 1u64;
    let garbage = rewrite(dir.path(), "garbage.bag", |m, _| {
        if let Msg::Camera(c) = m {
            let sos = c.data.windows(2).position(|w| w == [0xFF, 0xDA]).unwrap();
            let start = sos + 2 + usize::from(u16::from_be_bytes([c.data[sos + 2], c.data[sos + 3]]));
            let end = c.data.len() - 2;
            for b in &mut c.data[start..end] {
                seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
                *b = (seed >> 33) as u8;
            }
        }
        true
    });
    let r = run(&garbage, 0);
    let c = r.result.summary.counts;
    assert!(
        c.images_skipped * 100 >= c.images * 95, // measured: 353 of 362 (before: 16 of 362)
        "only {} of {} garbage frames dropped",
        c.images_skipped,
        c.images
    );
}

#[test]
fn a_truncated_bag_gives_the_run_of_what_was_read() {
    let dir = tempfile::tempdir().unwrap();
    let bytes = std::fs::read(base()).unwrap();
    let cut = dir.path().join("cut.bag");
    std::fs::write(&cut, &bytes[..bytes.len() * 99 / 100]).unwrap();
    let whole = run(base(), 0);
    let runs: Vec<BagRun> = [0, 2].into_iter().map(|w| run(&cut, w)).collect();
    for r in &runs {
        let e = r.read_error.as_ref().expect("the damage is reported").to_string();
        assert!(e.contains("cut.bag"), "{e}");
        let c = r.result.summary.counts;
        // the cut chunk (lz4) is lost whole: measured 339 of 362 images
        assert!(c.images * 100 >= whole.result.summary.counts.images * 90, "{c:?}");
        assert!(c.experiences * 100 >= whole.result.summary.counts.experiences * 80, "{c:?}");
        let loss = r.loss(bytes.len() as u64 * 99 / 100).unwrap();
        assert!(loss.contains("cut.bag"), "{loss}");
    }
    assert_eq!(runs[0].result.record, runs[1].result.record, "the same messages read in both modes");
    assert_eq!(runs[0].progress, runs[1].progress);
    assert!(whole.loss(bytes.len() as u64).is_none());
}
