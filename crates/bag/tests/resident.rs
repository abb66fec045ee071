//! Reading a bag does not keep the file resident: chunks are read with positional reads, so the process's
//! file-backed resident set does not grow with the bag (a memory map of the whole file would add its size).
mod common;
use cogmap_bag::{BagReader, Compression};
use common::*;

/// `RssFile` of this process, in KiB (Linux `/proc/self/status`).
fn rss_file_kib() -> u64 {
    let status = std::fs::read_to_string("/proc/self/status").expect("/proc/self/status");
    let line = status.lines().find(|l| l.starts_with("RssFile:")).expect("RssFile line");
    line.split_whitespace().nth(1).and_then(|v| v.parse().ok()).expect("RssFile value")
}

#[test]
fn reading_every_message_keeps_the_file_out_of_the_resident_set() {
    let dir = tempfile::tempdir().expect("tempdir");
    let path = dir.path().join("big.bag");
    // 20 s of 128 KiB images at 10 Hz, uncompressed, 1 MiB chunks: ≈ 26 MB of file.
    write_irat_like(&path, Compression::None, 1 << 20, 20, 128 * 1024);
    let size_kib = std::fs::metadata(&path).expect("stat").len() / 1024;
    assert!(size_kib > 25_000, "{size_kib} KiB");
    let before = rss_file_kib();
    let bag = BagReader::open(&path).expect("open");
    assert!(bag.is_indexed());
    let mut bytes = 0;
    for m in bag.messages(&[]) {
        bytes += m.expect("message").data.len();
    }
    assert!(bytes > 25_000_000, "{bytes} bytes read");
    let grown = rss_file_kib().saturating_sub(before);
    assert!(grown < size_kib / 8, "file-backed RSS grew by {grown} KiB reading a {size_kib} KiB bag");
}
