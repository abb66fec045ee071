//! Bad input never panics: cut bags, flipped bytes, bad magic and version, unknown compression, records running
//! past the end. A cut bag yields every message of the chunks before the cut, then one error naming the file.
mod common;
use cogmap_bag::{BagError, BagReader, Compression};
use common::*;
use std::collections::HashSet;
use std::path::Path;

/// Opens and drains a bag; returns the messages before the first error and that error.
fn drain(path: &Path) -> Result<(Written, Option<BagError>), BagError> {
    let bag = BagReader::open(path)?;
    let _ = bag.info();
    let mut got = Vec::new();
    let mut it = bag.messages(&[]);
    for m in it.by_ref() {
        match m {
            Ok(m) => {
                // Decoding garbage must fail cleanly too.
                let _ = m.decode::<cogmap_msgs::nav_msgs::Odometry>();
                let _ = m.decode::<cogmap_msgs::cogmap::ViewTemplate>();
                got.push((m.topic.to_string(), m.time.nanos(), m.data));
            }
            Err(e) => {
                assert!(it.next().is_none(), "an error ends the iteration");
                return Ok((got, Some(e)));
            }
        }
    }
    Ok((got, None))
}

fn sample(dir: &Path, c: Compression) -> (std::path::PathBuf, Written, Vec<u8>) {
    let path = dir.join(format!("full-{c}.bag"));
    let written = write_irat_like(&path, c, 16 * 1024, 3, 1500);
    let bytes = std::fs::read(&path).expect("read back");
    (path, written, bytes)
}

fn cut_at_many_offsets(c: Compression) {
    let dir = tempfile::tempdir().expect("tempdir");
    let (full, written, bytes) = sample(dir.path(), c);
    let info = BagReader::open(&full).expect("open").info();
    let chunk_offsets: Vec<u64> = info.chunks.iter().map(|c| c.offset).collect();
    assert!(chunk_offsets.len() >= 5, "{} chunks", chunk_offsets.len());
    let all: HashSet<(String, i64, Vec<u8>)> = written.iter().cloned().collect();
    let cut_path = dir.path().join("cut.bag");
    let mut cuts: Vec<usize> = (0..bytes.len()).step_by(97).collect();
    for &o in &chunk_offsets {
        cuts.extend([o as usize - 1, o as usize, o as usize + 1, o as usize + 30]);
    }
    cuts.extend([0, 5, 13, 14, 4116, 4117, bytes.len() - 1]);
    for cut in cuts.into_iter().filter(|&k| k < bytes.len()) {
        std::fs::write(&cut_path, &bytes[..cut]).expect("write cut");
        match drain(&cut_path) {
            Err(e) => {
                // Only a cut inside the version line or the file header may fail at open.
                assert!(cut < 4117, "cut at {cut}: open failed: {e}");
                assert!(e.to_string().contains("cut.bag"), "{e}");
            }
            Ok((got, err)) => {
                let e = err.unwrap_or_else(|| panic!("cut at {cut} of {}: no error reported", bytes.len()));
                assert!(e.to_string().contains("cut.bag"), "{e}");
                assert!(got.windows(2).all(|w| w[0].1 <= w[1].1), "cut at {cut}: not time ordered");
                assert!(got.iter().all(|m| all.contains(m)), "cut at {cut}: a message that was never written");
                // Every message of each chunk that ends before the cut (a chunk ends before the next begins).
                let whole: u64 = chunk_offsets
                    .windows(2)
                    .zip(&info.chunks)
                    .filter(|(w, _)| w[1] as usize <= cut)
                    .map(|(_, ch)| ch.messages)
                    .sum();
                assert!(got.len() as u64 >= whole, "cut at {cut}: {} messages, {whole} expected at least", got.len());
            }
        }
    }
}

common::for_each_compression!(cut_at_many_offsets => cut_none, cut_bz2, cut_lz4);

/// A bag cut inside its index still yields every message, then says the index is damaged.
#[test]
fn cut_inside_the_index_loses_no_message() {
    let dir = tempfile::tempdir().expect("tempdir");
    let (_, written, bytes) = sample(dir.path(), Compression::Lz4);
    let path = dir.path().join("cut-index.bag");
    std::fs::write(&path, &bytes[..bytes.len() - 10]).expect("write");
    let (got, err) = drain(&path).expect("opens");
    assert_eq!(got, time_sorted(written));
    assert!(matches!(err, Some(BagError::Truncated { .. })), "{err:?}");
}

/// An uncompressed chunk cut in the middle gives up the messages before the cut, not the whole chunk.
#[test]
fn cut_uncompressed_chunk_salvages_its_first_messages() {
    let dir = tempfile::tempdir().expect("tempdir");
    let (full, _, bytes) = sample(dir.path(), Compression::None);
    let info = BagReader::open(&full).expect("open").info();
    let second = &info.chunks[1];
    let path = dir.path().join("cut-chunk.bag");
    let cut = (info.chunks[2].offset as usize + second.offset as usize) / 2;
    std::fs::write(&path, &bytes[..cut]).expect("write");
    let (got, err) = drain(&path).expect("opens");
    assert!(got.len() as u64 > info.chunks[0].messages + 2, "{} messages", got.len());
    assert!((got.len() as u64) < info.chunks[0].messages + second.messages);
    match err {
        Some(BagError::Truncated { offset, ref what, .. }) => {
            assert_eq!(offset, second.offset, "{what}");
            assert!(what.contains("runs past the end"), "{what}");
        }
        e => panic!("expected Truncated, got {e:?}"),
    }
}

#[test]
fn flipped_bytes_never_panic() {
    let dir = tempfile::tempdir().expect("tempdir");
    for c in [Compression::None, Compression::Lz4, Compression::Bz2] {
        let (_, _, bytes) = sample(dir.path(), c);
        let path = dir.path().join("flip.bag");
        let mut outcomes = [0usize; 3];
        for (k, at) in (0..bytes.len()).step_by(bytes.len() / 150 + 1).chain(13..60).enumerate() {
            let mut b = bytes.clone();
            b[at] ^= [0xFF, 0x01, 0x80][k % 3];
            std::fs::write(&path, &b).expect("write");
            match drain(&path) {
                Err(_) => outcomes[0] += 1,
                Ok((_, Some(_))) => outcomes[1] += 1,
                Ok((_, None)) => outcomes[2] += 1,
            }
        }
        println!("{c}: open failed {}, error while reading {}, read through {}", outcomes[0], outcomes[1], outcomes[2]);
        assert!(outcomes[0] + outcomes[1] > 0, "{c}: no flip was noticed at all");
    }
}

#[test]
fn bad_magic_version_and_empty_file() {
    let dir = tempfile::tempdir().expect("tempdir");
    let p = dir.path().join("x.bag");
    std::fs::write(&p, b"hello world, this is not a bag").expect("write");
    assert!(matches!(BagReader::open(&p), Err(BagError::BadMagic { .. })));
    std::fs::write(&p, b"#ROSBAG V1.2\n....").expect("write");
    match BagReader::open(&p) {
        Err(BagError::UnsupportedVersion { version, .. }) => assert_eq!(version, "1.2"),
        r => panic!("{r:?}"),
    }
    std::fs::write(&p, b"").expect("write");
    let e = BagReader::open(&p).expect_err("empty");
    assert!(matches!(e, BagError::Truncated { offset: 0, .. }), "{e}");
    assert!(e.to_string().contains("x.bag"), "{e}");
    let e = BagReader::open(dir.path().join("missing.bag")).expect_err("missing");
    assert!(matches!(e, BagError::Io { .. }) && e.to_string().contains("missing.bag"), "{e}");
}

#[test]
fn unknown_compression_is_named() {
    let dir = tempfile::tempdir().expect("tempdir");
    let (full, written, mut bytes) = sample(dir.path(), Compression::Lz4);
    let info = BagReader::open(&full).expect("open").info();
    // Rename the third chunk's compression "lz4" to "zst".
    let at = info.chunks[2].offset as usize;
    let rel = bytes[at..at + 100].windows(15).position(|w| w == b"compression=lz4").expect("field") + at + 12;
    bytes[rel..rel + 3].copy_from_slice(b"zst");
    let path = dir.path().join("zst.bag");
    std::fs::write(&path, &bytes).expect("write");
    let (got, err) = drain(&path).expect("opens");
    match err {
        Some(BagError::UnknownCompression { ref name, offset, .. }) => {
            assert_eq!((name.as_str(), offset), ("zst", at as u64));
        }
        e => panic!("expected UnknownCompression, got {e:?}"),
    }
    let before = info.chunks[0].messages + info.chunks[1].messages;
    assert_eq!(got.len() as u64, before);
    assert!(got.len() < written.len());
    assert!(err.is_some_and(|e| e.to_string().contains("zst.bag") && e.to_string().contains("\"zst\"")));
}

#[test]
fn record_running_past_its_chunk_is_corrupt() {
    let dir = tempfile::tempdir().expect("tempdir");
    let (_, _, mut bytes) = sample(dir.path(), Compression::None);
    // The first message data record (header fields op, conn, time: 38 bytes) of the first chunk: make its data
    // length run far past the chunk.
    let field = bytes.windows(4).position(|w| w == b"op=\x02").expect("message record");
    let hs = field - 8;
    assert_eq!(u32::from_le_bytes([bytes[hs], bytes[hs + 1], bytes[hs + 2], bytes[hs + 3]]), 38);
    let dl = hs + 4 + 38;
    bytes[dl..dl + 4].copy_from_slice(&0x7FFF_0000u32.to_le_bytes());
    let path = dir.path().join("past.bag");
    std::fs::write(&path, &bytes).expect("write");
    let (_, err) = drain(&path).expect("opens");
    let e = err.expect("an error");
    assert!(matches!(e, BagError::Corrupt { .. }), "{e}");
    assert!(e.to_string().contains("past.bag"), "{e}");
}
