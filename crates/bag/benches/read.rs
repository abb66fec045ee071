//! Read (and write) throughput of cogmap-bag on an iRat-sized bag, against `std::fs::read` of the same file.
//!
//! Writes about 300 MB of ~12 KB `sensor_msgs/CompressedImage` at 20 Hz plus `nav_msgs/Odometry` at 20 Hz (the
//! iRat camera rate, one odometry message per frame) to a temporary directory, uncompressed and lz4, then reads
//! every message back in time order and the image topic alone. The image bytes are pseudo-random, as
//! incompressible as JPEG. Size with `COGMAP_BAG_BENCH_MB` (default 300). Temporary files are removed.
//!
//! Run with `cargo bench -p cogmap-bag --bench read`.
use cogmap_bag::{BagReader, BagWriter, Compression, Stamp};
use cogmap_msgs::convert::header;
use cogmap_msgs::{nav_msgs, sensor_msgs};
use std::time::Instant;

const IMAGE: &str = cogmap_msgs::topics::IRAT_CAMERA;
const ODOM: &str = cogmap_msgs::topics::IRAT_ODOM;
const IMAGE_BYTES: usize = 12 * 1024;

fn mb(bytes: u64, secs: f64) -> f64 {
    bytes as f64 / 1e6 / secs
}

type Result<T> = std::result::Result<T, Box<dyn std::error::Error>>;

fn main() -> Result<()> {
    let target_mb: u64 = std::env::var("COGMAP_BAG_BENCH_MB").ok().and_then(|v| v.parse().ok()).unwrap_or(300);
    let frames = (target_mb * 1_000_000 / (IMAGE_BYTES as u64 + 800)) as i64;
    let dir = tempfile::tempdir()?;
    println!("cogmap-bag read bench: {frames} images of {IMAGE_BYTES} B + {frames} odometry, target {target_mb} MB");
    let mut rng = 0x2545_F491_4F6C_DD1Du64;
    for c in [Compression::None, Compression::Lz4] {
        let path = dir.path().join(format!("bench-{c}.bag"));
        let size = write_bag(&path, c, frames, &mut rng)?;
        // Baseline: the raw file read (warm page cache, as the bag reads below).
        let t = Instant::now();
        let raw = std::fs::read(&path)?;
        let raw_s = t.elapsed().as_secs_f64();
        let raw_len = raw.len() as u64;
        drop(raw);
        println!("[{c}] std::fs::read baseline: {:.0} MB/s ({raw_s:.3} s)", mb(raw_len, raw_s));
        for topics in [&[][..], &[IMAGE][..]] {
            read_pass(&path, c, topics, size, raw_s)?;
        }
        // Typed decoding of every image, for scale.
        let bag = BagReader::open(&path)?;
        let t = Instant::now();
        let mut n = 0u64;
        for m in bag.messages(&[IMAGE]) {
            let im: sensor_msgs::CompressedImage = m?.decode()?;
            n += im.data.len() as u64 / IMAGE_BYTES as u64;
        }
        let s = t.elapsed().as_secs_f64();
        println!("[{c}] read+decode images: {n} in {s:.3} s: {:.0} msgs/s", n as f64 / s);
        std::fs::remove_file(&path)?;
    }
    Ok(())
}

/// Writes `frames` pseudo-random images and as many odometry messages to `path`; returns its size.
fn write_bag(path: &std::path::Path, c: Compression, frames: i64, rng: &mut u64) -> Result<u64> {
    let mut image = sensor_msgs::CompressedImage { format: "jpeg".into(), ..Default::default() };
    image.data = vec![0u8; IMAGE_BYTES];
    let t = Instant::now();
    let mut w = BagWriter::create(path, c)?;
    let ci = w.add_connection::<sensor_msgs::CompressedImage>(IMAGE)?;
    let co = w.add_connection::<nav_msgs::Odometry>(ODOM)?;
    let mut odom = nav_msgs::Odometry::default();
    for k in 0..frames {
        let ts = Stamp(1_322_458_898_000_000_000 + k * 50_000_000);
        for chunk in image.data.chunks_mut(8) {
            *rng ^= *rng << 13;
            *rng ^= *rng >> 7;
            *rng ^= *rng << 17;
            chunk.copy_from_slice(&rng.to_le_bytes()[..chunk.len()]);
        }
        image.header = header(ts, "camera");
        w.write(ci, ts, &image)?;
        let to = Stamp(ts.nanos() + 25_000_000);
        odom.header = header(to, "odom");
        odom.twist.twist.linear.x = 0.1;
        w.write(co, to, &odom)?;
    }
    let s = w.finish()?;
    let write_s = t.elapsed().as_secs_f64();
    let size = s.bytes;
    println!(
        "[{c}] wrote {:.1} MB, {} messages, {} chunks in {write_s:.2} s: {:.0} MB/s, {:.0} msgs/s",
        size as f64 / 1e6,
        s.messages,
        s.chunks,
        mb(size, write_s),
        s.messages as f64 / write_s
    );
    Ok(size)
}

/// Reads every message of `topics` (all when empty) in time order and prints the throughput against the
/// raw read's `raw_s`.
fn read_pass(path: &std::path::Path, c: Compression, topics: &[&str], size: u64, raw_s: f64) -> Result<()> {
    let t = Instant::now();
    let bag = BagReader::open(path)?;
    let (mut n, mut payload, mut most) = (0u64, 0u64, 0usize);
    let mut it = bag.messages(topics);
    let mut last = Stamp(i64::MIN);
    while let Some(m) = it.next() {
        let m = m?;
        assert!(m.time >= last, "time order");
        last = m.time;
        n += 1;
        payload += m.data.len() as u64;
        most = most.max(it.buffered());
    }
    let s = t.elapsed().as_secs_f64();
    println!(
        "[{c}] read {:<12} {n:>7} msgs in {s:.3} s: {:.0} MB/s of file, {:.0} MB/s of payload, {:.0} msgs/s, \
         {:.2}x the raw read time, at most {most} messages buffered",
        if topics.is_empty() { "all topics" } else { "images" },
        mb(size, s),
        mb(payload, s),
        n as f64 / s,
        s / raw_s
    );
    Ok(())
}
