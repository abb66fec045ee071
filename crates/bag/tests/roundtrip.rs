//! Write bags with cogmap's message types and read them back: every compression, time order, topic filters,
//! connection metadata and typed decoding.
mod common;
use cogmap_bag::{BagError, BagReader, BagWriter, Compression, Stamp};
use cogmap_msgs::{cogmap, geometry_msgs, nav_msgs, sensor_msgs};
use common::*;

fn read_all(bag: &BagReader, topics: &[&str]) -> Written {
    bag.messages(topics)
        .map(|m| m.map(|m| (m.topic.to_string(), m.time.nanos(), m.data)))
        .collect::<Result<_, _>>()
        .expect("all messages read")
}

fn round_trip(compression: Compression) {
    let dir = tempfile::tempdir().expect("tempdir");
    let path = dir.path().join("rt.bag");
    // 12 s, 4 KiB images, 64 KiB chunks: several chunks.
    let written = write_irat_like(&path, compression, 64 * 1024, 12, 4096);
    assert!(!dir.path().join("rt.bag.active").exists(), ".active must be renamed away");
    let bag = BagReader::open(&path).expect("open");
    assert!(bag.is_indexed());
    assert!(bag.damage().is_none());
    let got = read_all(&bag, &[]);
    assert_eq!(got.len(), 240 + 3 * 120);
    assert_eq!(got, time_sorted(written.clone()));

    let info = bag.info();
    assert_eq!(info.messages, 600);
    assert!(info.chunks.len() >= 6, "{} chunks", info.chunks.len());
    assert!(info.chunks.iter().all(|c| c.compression == compression));
    assert_eq!(info.start, Stamp(T0));
    assert_eq!(info.end, Stamp(written.iter().map(|m| m.1).max().expect("messages")));
    let counts: Vec<(&str, &str, u64)> =
        info.topics.iter().map(|t| (t.topic.as_str(), t.msg_type.as_str(), t.count)).collect();
    assert_eq!(
        counts,
        [
            (IMAGE, "sensor_msgs/CompressedImage", 120),
            (ODOM, "nav_msgs/Odometry", 240),
            (VIEW, "cogmap/ViewTemplate", 120),
            (POSE, "geometry_msgs/PoseStamped", 120),
        ]
    );
    if compression != Compression::None {
        let (_, n, packed, plain) = info.compression_totals()[0];
        assert_eq!(n, info.chunks.len());
        assert!(packed < plain, "{compression}: {packed} compressed vs {plain} plain");
    }

    // Typed decoding of each type gives back what was written.
    let mut images = 0;
    for m in bag.messages(&[IMAGE, VIEW]) {
        let m = m.expect("message");
        match &*m.topic {
            IMAGE => {
                let im: sensor_msgs::CompressedImage = m.decode().expect("decode image");
                assert_eq!(cogmap_msgs::convert::stamp_from_ros(im.header.stamp), m.time);
                assert_eq!(&im.data[..2], &[0xFF, 0xD8]);
                assert_eq!(im.data.len(), 4096);
                assert_eq!(&*m.md5sum, "8f7a12909da2c9d3332d540a0977563f");
                images += 1;
            }
            VIEW => {
                let v: cogmap::ViewTemplate = m.decode().expect("decode view template");
                assert_eq!(v.relative_rad, 0.25 * f64::from(v.current_id));
            }
            t => panic!("unexpected topic {t}"),
        }
    }
    assert_eq!(images, 120);
    let o: nav_msgs::Odometry = bag.messages(&[ODOM]).nth(10).expect("11th").expect("ok").decode().expect("odom");
    assert!((o.twist.twist.linear.x - 0.11).abs() < 1e-12);
    assert_eq!(o.child_frame_id, "base_link");
    let p: geometry_msgs::PoseStamped = bag.messages(&[POSE]).nth(3).expect("4th").expect("ok").decode().expect("pose");
    assert!((p.pose.position.x - 0.06).abs() < 1e-12);
}

common::for_each_compression!(round_trip => round_trip_none, round_trip_bz2, round_trip_lz4);

#[test]
fn connections_carry_type_md5_and_full_definition() {
    let dir = tempfile::tempdir().expect("tempdir");
    let path = dir.path().join("c.bag");
    write_irat_like(&path, Compression::None, 768 * 1024, 1, 100);
    let bag = BagReader::open(&path).expect("open");
    let c = bag.connections();
    assert_eq!(c.len(), 4);
    let odom = c.iter().find(|c| c.topic == ODOM).expect("odom connection");
    assert_eq!(odom.msg_type, "nav_msgs/Odometry");
    assert_eq!(odom.md5sum, "cd5e73d190d741a2f92e81eda573aca7");
    // The full text with dependencies, as rosbag record stores it.
    for dep in ["MSG: std_msgs/Header", "MSG: geometry_msgs/PoseWithCovariance", "MSG: geometry_msgs/Vector3"] {
        assert!(odom.definition.contains(dep), "definition lacks {dep}:\n{}", odom.definition);
    }
    let vt = c.iter().find(|c| c.topic == VIEW).expect("view connection");
    assert_eq!(vt.md5sum, "a3978e682f73dc18ef3727352b92d92e");
}

#[test]
fn out_of_order_writes_read_back_sorted_with_bounded_memory() {
    let dir = tempfile::tempdir().expect("tempdir");
    let path = dir.path().join("ooo.bag");
    let mut w = BagWriter::create(&path, Compression::Lz4).expect("create").with_chunk_threshold(2000);
    let a = w.add_connection::<nav_msgs::Odometry>("/a").expect("conn");
    let b = w.add_connection::<cogmap::ViewTemplate>("/b").expect("conn");
    // Times jitter backwards by up to 0.3 s around a rising clock; connections interleave.
    let mut times = Vec::new();
    for k in 0..2000i64 {
        let jitter = [0, 300, -200, 100, -300, 250][(k % 6) as usize];
        let t = Stamp(T0 + k * 10_000_000 + jitter * 1_000_000);
        times.push(t.nanos());
        if k % 3 == 0 {
            w.write(b, t, &view(t, k as u32)).expect("write");
        } else {
            w.write(a, t, &odom(t, k as f64, 0.0)).expect("write");
        }
    }
    let s = w.finish().expect("finish");
    assert!(s.chunks > 50, "{} chunks", s.chunks);
    assert_eq!(s.start, Some(Stamp(*times.iter().min().expect("times"))));
    let bag = BagReader::open(&path).expect("open");
    let mut it = bag.messages(&[]);
    let mut got = Vec::new();
    let mut most = 0;
    while let Some(m) = it.next() {
        got.push(m.expect("message").time.nanos());
        most = most.max(it.buffered());
    }
    times.sort_unstable();
    assert_eq!(got, times);
    // 0.6 s of overlap at 100 msg/s: a few chunks' worth, not the 2000 messages of the file.
    assert!(most < 200, "merge buffered {most} messages");
    // A topic filter keeps order and skips the other topic's messages.
    let b_times: Vec<i64> = bag.messages(&["/b"]).map(|m| m.expect("ok").time.nanos()).collect();
    assert_eq!(b_times.len(), 667);
    assert!(b_times.windows(2).all(|w| w[0] <= w[1]));
}

#[test]
fn decode_as_the_wrong_type_names_topic_time_and_type() {
    let dir = tempfile::tempdir().expect("tempdir");
    let path = dir.path().join("d.bag");
    write_irat_like(&path, Compression::None, 768 * 1024, 1, 100);
    let bag = BagReader::open(&path).expect("open");
    let m = bag.messages(&[VIEW]).next().expect("one").expect("ok");
    // A ViewTemplate's bytes are too short for an Odometry.
    let e = m.decode::<nav_msgs::Odometry>().expect_err("must not decode");
    assert!(matches!(e, BagError::Decode { .. }));
    let text = e.to_string();
    assert!(
        text.contains(VIEW) && text.contains("cogmap/ViewTemplate") && text.contains(&m.time.to_string()),
        "{text}"
    );
    // An Odometry decoded as a ViewTemplate leaves bytes over: also an error.
    let m = bag.messages(&[ODOM]).next().expect("one").expect("ok");
    let e = m.decode::<cogmap::ViewTemplate>().expect_err("leftover bytes");
    assert!(e.to_string().contains("left over"), "{e}");
}

#[test]
fn writer_rejects_bad_input() {
    let dir = tempfile::tempdir().expect("tempdir");
    let path = dir.path().join("w.bag");
    let mut w = BagWriter::create(&path, Compression::None).expect("create");
    assert!(matches!(w.add_raw_connection("/x", "a/B", "XYZ", ""), Err(BagError::InvalidInput { .. })));
    assert!(matches!(
        w.add_raw_connection("", "a/B", "992ce8a1687cec8c8bd883ec73ca41d1", ""),
        Err(BagError::InvalidInput { .. })
    ));
    let c =
        w.add_raw_connection("/x", "std_msgs/String", "992ce8a1687cec8c8bd883ec73ca41d1", "string data\n").expect("ok");
    assert!(matches!(w.write_raw(cogmap_bag::ConnId(9), Stamp(1), b""), Err(BagError::InvalidInput { .. })));
    assert!(matches!(w.write_raw(c, Stamp(-1), b""), Err(BagError::InvalidInput { .. })));
    assert!(matches!(w.write_raw(c, Stamp(i64::MAX), b""), Err(BagError::InvalidInput { .. })));
    // An empty bag is still a valid bag.
    let s = w.finish().expect("finish");
    assert_eq!((s.messages, s.chunks, s.connections, s.start), (0, 0, 1, None));
    let bag = BagReader::open(&path).expect("open empty");
    assert_eq!(bag.messages(&[]).count(), 0);
    assert_eq!(bag.info().topics[0].count, 0);
    assert!(matches!(
        BagWriter::create(dir.path().join("no/such/dir.bag"), Compression::None),
        Err(BagError::Io { .. })
    ));
}
