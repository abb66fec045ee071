//! The byte mutations of cogmap's bounded fuzz tests (`crates/*/tests/fuzz_*.rs`, included with `#[path]`
//! so that every target mutates its corpus the same way): proptest draws a list of edits and applies them
//! to a seed input. Each test runs a fixed number of cases (`CASES`), never a time budget, so a run does
//! the same work on a loaded machine; failures are saved under the test's `*.proptest-regressions` file,
//! which is committed and replayed first.
#![allow(dead_code)]
use proptest::prelude::*;

/// Cases per fuzz target in `cargo test`.
pub const CASES: u32 = 256;

/// One edit of a byte string.
#[derive(Debug, Clone)]
pub enum Edit {
    /// XOR the byte at a position with a value.
    Flip(prop::sample::Index, u8),
    /// Overwrite the byte at a position.
    Set(prop::sample::Index, u8),
    /// Insert a byte before a position.
    Insert(prop::sample::Index, u8),
    /// Cut the input at a position.
    Truncate(prop::sample::Index),
    /// Remove up to 16 bytes at a position.
    Remove(prop::sample::Index, u8),
    /// Copy up to 64 bytes from one position to another (repeated structure).
    Splice(prop::sample::Index, prop::sample::Index, u8),
}

/// A strategy for one edit.
pub fn edit() -> impl Strategy<Value = Edit> {
    let i = any::<prop::sample::Index>;
    prop_oneof![
        4 => (i(), any::<u8>()).prop_map(|(p, v)| Edit::Flip(p, v)),
        2 => (i(), any::<u8>()).prop_map(|(p, v)| Edit::Set(p, v)),
        1 => (i(), any::<u8>()).prop_map(|(p, v)| Edit::Insert(p, v)),
        1 => i().prop_map(Edit::Truncate),
        1 => (i(), any::<u8>()).prop_map(|(p, n)| Edit::Remove(p, n)),
        1 => (i(), i(), any::<u8>()).prop_map(|(a, b, n)| Edit::Splice(a, b, n)),
    ]
}

/// 1 to 8 edits.
pub fn edits() -> impl Strategy<Value = Vec<Edit>> {
    prop::collection::vec(edit(), 1..8)
}

/// `seed` with `edits` applied, in order.
pub fn apply(seed: &[u8], edits: &[Edit]) -> Vec<u8> {
    let mut b = seed.to_vec();
    for e in edits {
        if b.is_empty() {
            break;
        }
        let n = b.len();
        match e {
            Edit::Flip(p, v) => b[p.index(n)] ^= v.max(&1),
            Edit::Set(p, v) => b[p.index(n)] = *v,
            Edit::Insert(p, v) => b.insert(p.index(n + 1), *v),
            Edit::Truncate(p) => b.truncate(p.index(n)),
            Edit::Remove(p, k) => {
                let at = p.index(n);
                b.drain(at..(at + usize::from(k % 16) + 1).min(n));
            }
            Edit::Splice(from, to, k) => {
                let (a, t) = (from.index(n), to.index(n));
                let len = (usize::from(k % 64) + 1).min(n - a).min(n - t);
                let chunk = b[a..a + len].to_vec();
                b[t..t + len].copy_from_slice(&chunk);
            }
        }
    }
    b
}

/// The proptest configuration of every fuzz target: `cases` cases, regressions persisted beside the test
/// source, bounded shrinking.
pub fn config(cases: u32) -> ProptestConfig {
    ProptestConfig {
        cases,
        max_shrink_iters: 2048,
        failure_persistence: Some(Box::new(prop::test_runner::FileFailurePersistence::WithSource(
            "proptest-regressions",
        ))),
        ..ProptestConfig::default()
    }
}
