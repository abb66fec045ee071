//! The bags this crate writes, read by ROS's own tools: `rosbag info`, `rosbag check`, Python's `rosbag`
//! module (`/usr/bin/python3`), and the `rosbag` crate directly. A test whose ROS tool is missing fails,
//! unless `COGMAP_SKIP_ROS_TOOLS=1` (the policy: `tests/tools/policy.rs`).
mod common;
use cogmap_bag::Compression;
use common::*;
use std::path::Path;
use std::process::Command;

fn rosbag_cli() -> Option<&'static str> {
    let p = "/usr/bin/rosbag";
    let present = Path::new(p).exists();
    common::policy::available("ROS's rosbag command (/usr/bin/rosbag)", common::policy::ROS_TOOLS, present).then_some(p)
}

fn run(cmd: &str, args: &[&str]) -> String {
    let out = Command::new(cmd).args(args).output().expect("run tool");
    let text = format!("{}{}", String::from_utf8_lossy(&out.stdout), String::from_utf8_lossy(&out.stderr));
    assert!(out.status.success(), "{cmd} {args:?} failed:\n{text}");
    text
}

fn sample(dir: &Path, compression: Compression) -> (std::path::PathBuf, Written) {
    let path = dir.join(format!("ros-{compression}.bag"));
    let w = write_irat_like(&path, compression, 64 * 1024, 6, 3000);
    (path, w)
}

fn rosbag_info_lists_topics(compression: Compression) {
    let Some(rosbag) = rosbag_cli() else { return };
    let dir = tempfile::tempdir().expect("tempdir");
    let (path, _) = sample(dir.path(), compression);
    let text = run(rosbag, &["info", path.to_str().expect("utf-8 path")]);
    println!("{text}");
    let line = |key: &str| text.lines().find(|l| l.trim_start().starts_with(key)).unwrap_or_default().to_string();
    assert!(line("messages:").contains("300"), "{text}");
    assert!(line("compression:").contains(compression.as_str()), "{text}");
    for (topic, n, ty) in [
        (IMAGE, 60, "sensor_msgs/CompressedImage"),
        (ODOM, 120, "nav_msgs/Odometry"),
        (POSE, 60, "geometry_msgs/PoseStamped"),
        (VIEW, 60, "cogmap/ViewTemplate"),
    ] {
        let l = text.lines().find(|l| l.contains(topic)).unwrap_or_else(|| panic!("{topic} missing:\n{text}"));
        assert!(l.contains(&format!("{n} msgs")) && l.contains(ty), "{l}");
    }
    assert!(
        line("types:").contains("[8f7a12909da2c9d3332d540a0977563f]")
            || text.contains("8f7a12909da2c9d3332d540a0977563f")
    );
    assert!(text.contains("duration:") && line("duration:").contains("6.0s"), "{text}");
}

common::for_each_compression!(rosbag_info_lists_topics => rosbag_info_none, rosbag_info_bz2, rosbag_info_lz4);

/// `rosbag check` needs Python classes for every type, so this bag holds only standard types (for
/// cogmap/ViewTemplate it would print "To: Unknown" for want of a genpy module, not for a fault of the bag).
#[test]
fn rosbag_check_accepts_the_bags() {
    let Some(rosbag) = rosbag_cli() else { return };
    let dir = tempfile::tempdir().expect("tempdir");
    for c in [Compression::None, Compression::Bz2, Compression::Lz4] {
        let path = dir.path().join(format!("check-{c}.bag"));
        let mut w = cogmap_bag::BagWriter::create(&path, c).expect("create").with_chunk_threshold(16 * 1024);
        let ci = w.add_connection::<cogmap_msgs::sensor_msgs::CompressedImage>(IMAGE).expect("conn");
        let co = w.add_connection::<cogmap_msgs::nav_msgs::Odometry>(ODOM).expect("conn");
        for k in 0..100i64 {
            let t = cogmap_bag::Stamp(T0 + k * 50_000_000);
            w.write(co, t, &odom(t, 0.1, 0.0)).expect("write");
            if k % 2 == 0 {
                w.write(ci, t, &image(t, 2000, k as u8)).expect("write");
            }
        }
        w.finish().expect("finish");
        let text = run(rosbag, &["check", path.to_str().expect("utf-8 path")]);
        println!("{c}: {text}");
        assert!(text.contains("Bag file does not need any migrations"), "{c}: {text}");
    }
}

/// Python's rosbag reads every message of every compression, in time order, with the right topic, type, MD5,
/// time and bytes; and with `raw=False` it deserialises each from the stored definition.
#[test]
fn python_rosbag_reads_every_message() {
    let Some(py) = python() else { return };
    let dir = tempfile::tempdir().expect("tempdir");
    let script = r#"
import sys, rosbag, hashlib
b = rosbag.Bag(sys.argv[1])
for topic, raw, t in b.read_messages(raw=True):
    print(topic, raw[0], raw[2], t.to_nsec(), hashlib.md5(raw[1]).hexdigest())
n = 0
for topic, msg, t in b.read_messages():
    n += 1
    assert msg.header.stamp.to_nsec() == t.to_nsec() or topic == "/irat_red/view_template", (topic, t)
print("decoded", n)
"#;
    for c in [Compression::None, Compression::Bz2, Compression::Lz4] {
        let (path, written) = sample(dir.path(), c);
        let text = run(py, &["-c", script, path.to_str().expect("utf-8 path")]);
        let lines: Vec<&str> = text.lines().collect();
        let expected = time_sorted(written);
        assert_eq!(lines.len(), expected.len() + 1, "{c}: {text}");
        assert_eq!(lines[expected.len()], format!("decoded {}", expected.len()));
        let md5_of_type = |topic: &str| match topic {
            IMAGE => "sensor_msgs/CompressedImage 8f7a12909da2c9d3332d540a0977563f",
            ODOM => "nav_msgs/Odometry cd5e73d190d741a2f92e81eda573aca7",
            POSE => "geometry_msgs/PoseStamped d3812c3cbc69362b77dc0b19b345f8f5",
            _ => "cogmap/ViewTemplate a3978e682f73dc18ef3727352b92d92e",
        };
        for (line, (topic, t, data)) in lines.iter().zip(&expected) {
            let want = format!("{topic} {} {t} {}", md5_of_type(topic), md5_hex(data));
            assert_eq!(*line, want, "{c}");
        }
    }
}

/// A tiny MD5 (RFC 1321) so the test compares payload digests without another dependency.
fn md5_hex(data: &[u8]) -> String {
    const S: [u32; 64] = [
        7, 12, 17, 22, 7, 12, 17, 22, 7, 12, 17, 22, 7, 12, 17, 22, 5, 9, 14, 20, 5, 9, 14, 20, 5, 9, 14, 20, 5, 9, 14,
        20, 4, 11, 16, 23, 4, 11, 16, 23, 4, 11, 16, 23, 4, 11, 16, 23, 6, 10, 15, 21, 6, 10, 15, 21, 6, 10, 15, 21, 6,
        10, 15, 21,
    ];
    let k: Vec<u32> = (0..64).map(|i| ((i as f64 + 1.0).sin().abs() * 4294967296.0) as u32).collect();
    let (mut a0, mut b0, mut c0, mut d0) = (0x67452301u32, 0xefcdab89u32, 0x98badcfeu32, 0x10325476u32);
    let mut msg = data.to_vec();
    msg.push(0x80);
    while msg.len() % 64 != 56 {
        msg.push(0);
    }
    msg.extend_from_slice(&((data.len() as u64).wrapping_mul(8)).to_le_bytes());
    for block in msg.chunks(64) {
        let m: Vec<u32> = block.chunks(4).map(|w| u32::from_le_bytes([w[0], w[1], w[2], w[3]])).collect();
        let (mut a, mut b, mut c, mut d) = (a0, b0, c0, d0);
        for i in 0..64 {
            let (f, g) = match i / 16 {
                0 => ((b & c) | (!b & d), i),
                1 => ((d & b) | (!d & c), (5 * i + 1) % 16),
                2 => (b ^ c ^ d, (3 * i + 5) % 16),
                _ => (c ^ (b | !d), (7 * i) % 16),
            };
            let f2 = f.wrapping_add(a).wrapping_add(k[i]).wrapping_add(m[g]);
            a = d;
            d = c;
            c = b;
            b = b.wrapping_add(f2.rotate_left(S[i]));
        }
        a0 = a0.wrapping_add(a);
        b0 = b0.wrapping_add(b);
        c0 = c0.wrapping_add(c);
        d0 = d0.wrapping_add(d);
    }
    [a0, b0, c0, d0].iter().flat_map(|w| w.to_le_bytes()).map(|b| format!("{b:02x}")).collect()
}

#[test]
fn md5_helper_matches_rfc_1321() {
    assert_eq!(md5_hex(b""), "d41d8cd98f00b204e9800998ecf8427e");
    assert_eq!(md5_hex(b"The quick brown fox jumps over the lazy dog"), "9e107d9d372bb6826bd81d3542a419d6");
}

/// The stored definitions are the ones genpy computes (`_full_text`), so tools that rebuild classes from the
/// bag (Python's rosbag, rqt_bag) get the same types.
#[test]
fn definitions_equal_genpy_full_text() {
    let Some(py) = python() else { return };
    let dir = tempfile::tempdir().expect("tempdir");
    let (path, _) = sample(dir.path(), Compression::None);
    let bag = cogmap_bag::BagReader::open(&path).expect("open");
    let script = "import sys, importlib; p, n = sys.argv[1].split('/'); \
                  sys.stdout.write(getattr(importlib.import_module(p + '.msg'), n)._full_text)";
    for c in bag.connections().iter().filter(|c| !c.msg_type.starts_with("cogmap/")) {
        let text = run(py, &["-c", script, &c.msg_type]);
        assert_eq!(c.definition.trim_end(), text.trim_end(), "{}", c.msg_type);
    }
}

/// The `rosbag` crate reads the bags with its own iterators (chunks in file order).
#[test]
fn rosbag_crate_reads_every_message() {
    let dir = tempfile::tempdir().expect("tempdir");
    for c in [Compression::None, Compression::Bz2, Compression::Lz4] {
        let (path, written) = sample(dir.path(), c);
        let bag = rosbag::RosBag::new(&path).expect("rosbag crate opens");
        let mut n = 0;
        for rec in bag.chunk_records() {
            if let rosbag::ChunkRecord::Chunk(chunk) = rec.expect("chunk record") {
                for m in chunk.messages() {
                    if let rosbag::MessageRecord::MessageData(_) = m.expect("message record") {
                        n += 1;
                    }
                }
            }
        }
        assert_eq!(n, written.len(), "{c}");
    }
}
