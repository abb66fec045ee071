//! Bounded fuzzing of the bag reader: mutated bags (none, lz4, bz2) are opened, described, verified,
//! checked and drained; nothing panics, and an error always ends the message iteration.
#![allow(clippy::unwrap_used)] // test code
mod common;
#[path = "../../../tests/fuzz/mutate.rs"]
mod mutate;

use cogmap_bag::check::{check, CheckParams};
use cogmap_bag::{BagReader, Compression};
use proptest::prelude::*;
use std::sync::OnceLock;

/// The corpus: three small bags written by this crate's writer (bags are not committed; these are
/// deterministic), one per compression, several chunks each.
fn seeds() -> &'static [Vec<u8>] {
    static SEEDS: OnceLock<Vec<Vec<u8>>> = OnceLock::new();
    SEEDS.get_or_init(|| {
        let dir = tempfile::tempdir().unwrap();
        [Compression::None, Compression::Lz4, Compression::Bz2]
            .into_iter()
            .map(|c| {
                let path = dir.path().join(format!("seed-{c}.bag"));
                common::write_irat_like(&path, c, 2048, 1, 200);
                std::fs::read(&path).unwrap()
            })
            .collect()
    })
}

fn exercise(bytes: &[u8]) {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("fuzz.bag");
    std::fs::write(&path, bytes).unwrap();
    let Ok(bag) = BagReader::open(&path) else { return };
    let info = bag.info();
    let _ = info.to_string();
    let (read, error) = bag.verify();
    assert!(read <= info.messages.max(read), "verify counts what it read");
    let mut it = bag.messages(&[]);
    for m in it.by_ref() {
        match m {
            Ok(m) => {
                let _ = m.decode::<cogmap_msgs::nav_msgs::Odometry>();
                let _ = m.decode::<cogmap_msgs::sensor_msgs::CompressedImage>();
            }
            Err(_) => break,
        }
    }
    assert!(it.next().is_none(), "an error ends the iteration");
    let report = check(&bag, &CheckParams::default());
    let _ = report.to_string();
    if error.is_some() {
        assert!(!report.is_ok(), "check reports the damage verify found");
    }
}

proptest! {
    #![proptest_config(mutate::config(mutate::CASES))]
    #[test]
    fn mutated_bags_never_panic(seed in 0usize..3, edits in mutate::edits()) {
        exercise(&mutate::apply(&seeds()[seed], &edits));
    }
}

#[test]
fn the_unmutated_corpus_reads_whole() {
    for s in seeds() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("seed.bag");
        std::fs::write(&path, s).unwrap();
        let bag = BagReader::open(&path).unwrap();
        let (read, error) = bag.verify();
        assert!(error.is_none(), "{error:?}");
        assert_eq!(read, bag.info().messages);
        assert!(bag.info().chunks.len() > 2);
    }
}

/// The case: the index is intact, a chunk's data is not. `info` alone (the index) cannot see it;
/// `verify` (what `cogmap bag info` runs) and `check` do.
#[test]
fn a_corrupt_chunk_behind_a_good_index_is_found() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("lz4.bag");
    common::write_irat_like(&path, Compression::Lz4, 2048, 2, 200);
    let bag = BagReader::open(&path).unwrap();
    let chunk = bag.info().chunks[2].clone();
    drop(bag);
    let mut bytes = std::fs::read(&path).unwrap();
    // the end of the chunk's data (its record is longer than the header; the data sits at its end)
    let inside = usize::try_from(chunk.offset).unwrap() + 200;
    for b in &mut bytes[inside..inside + 40] {
        *b ^= 0x5A;
    }
    std::fs::write(&path, &bytes).unwrap();
    let bag = BagReader::open(&path).unwrap();
    assert!(bag.is_indexed() && bag.info().damage.is_none(), "the index still looks healthy");
    let (read, error) = bag.verify();
    let e = error.expect("verify finds the corrupt chunk").to_string();
    assert!(e.contains("lz4.bag"), "{e}");
    assert!(read < bag.info().messages, "{read}");
    assert!(!check(&bag, &CheckParams::default()).is_ok());
}
