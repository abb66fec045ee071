//! Bounded fuzzing of the two file readers of the experience map: the g2o reader (mutated files of
//! `tests/corpus/`) and the map-file loader (mutated saved maps). Nothing panics; what the g2o reader
//! accepts is finite with positive-definite information matrices.
#![allow(clippy::unwrap_used)] // test code
#[path = "../../../tests/fuzz/mutate.rs"]
mod mutate;

use cogmap_core::{ActionKind, Odometry, Stamp, TopologicalAction};
use cogmap_expmap::{g2o, ExperienceMap, Params};
use proptest::prelude::*;
use std::path::Path;
use std::sync::OnceLock;

fn corpus() -> &'static [Vec<u8>] {
    static CORPUS: OnceLock<Vec<Vec<u8>>> = OnceLock::new();
    CORPUS.get_or_init(|| {
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/corpus");
        let mut files: Vec<_> = std::fs::read_dir(dir).unwrap().map(|e| e.unwrap().path()).collect();
        files.sort();
        files.iter().filter(|p| p.extension().is_some_and(|e| e == "g2o")).map(|p| std::fs::read(p).unwrap()).collect()
    })
}

/// A saved map with a loop closure (the map-file corpus; written by `save`, so always the current format).
fn saved_map() -> &'static [u8] {
    static MAP: OnceLock<Vec<u8>> = OnceLock::new();
    MAP.get_or_init(|| {
        let mut map = ExperienceMap::new(Params::default(), cogmap_core::OdometryParams::default());
        let mut t = 10.0;
        map.on_odometry(&Odometry::new(Stamp::from_secs_f64(t), 0.0, 0.0));
        let act = |map: &mut ExperienceMap, kind, src_id, dest_id| {
            map.on_action(&TopologicalAction {
                stamp: Stamp(i64::from(dest_id)),
                kind,
                src_id,
                dest_id,
                relative_rad: 0.0,
            })
            .unwrap();
        };
        act(&mut map, ActionKind::CreateNode, 0, 0);
        for id in 1..6u32 {
            for _ in 0..5 {
                t += 0.1;
                map.on_odometry(&Odometry::new(Stamp::from_secs_f64(t), 0.3, 1.0));
            }
            act(&mut map, ActionKind::CreateNode, id - 1, id);
        }
        act(&mut map, ActionKind::CreateEdge, 5, 1);
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("map.json");
        map.save(&path).unwrap();
        std::fs::read(&path).unwrap()
    })
}

fn check_g2o(bytes: &[u8]) {
    let Ok(g) = g2o::read(bytes) else { return };
    assert_eq!(g.ids.len(), g.poses.len());
    assert!(g.ids.windows(2).all(|w| w[0] < w[1]), "ids sorted and unique");
    assert!(g.poses.iter().all(|p| p.x.is_finite() && p.y.is_finite() && p.theta.is_finite()));
    for e in &g.edges {
        let o = &e.information;
        assert!(e.from < g.poses.len() && e.to < g.poses.len());
        assert!(o[0][0] > 0.0 && o[0][0] * o[1][1] - o[0][1] * o[1][0] > 0.0, "accepted {o:?}");
    }
}

proptest! {
    #![proptest_config(mutate::config(mutate::CASES))]
    #[test]
    fn mutated_g2o_files_never_panic(seed in any::<prop::sample::Index>(), edits in mutate::edits()) {
        let c = corpus();
        check_g2o(&mutate::apply(&c[seed.index(c.len())], &edits));
    }

    #[test]
    fn g2o_lines_of_random_tokens_never_panic(lines in prop::collection::vec(
        prop::collection::vec(prop_oneof![
            Just("VERTEX_SE2".to_string()), Just("EDGE_SE2".to_string()), Just("FIX".to_string()),
            Just("#".to_string()), Just("nan".to_string()), Just("-inf".to_string()), Just("1e308".to_string()),
            (0u32..6).prop_map(|v| v.to_string()), any::<f64>().prop_map(|v| v.to_string()),
        ], 0..13),
        0..12,
    )) {
        let text: String = lines.iter().map(|l| l.join(" ") + "\n").collect();
        check_g2o(text.as_bytes());
    }

    #[test]
    fn mutated_map_files_never_panic(edits in mutate::edits()) {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("map.json");
        let bytes = mutate::apply(saved_map(), &edits);
        std::fs::write(&path, &bytes).unwrap();
        if let Ok(mut map) = ExperienceMap::load(&path, Params::default(), cogmap_core::OdometryParams::default()) {
            // a loaded map keeps working
            map.on_odometry(&Odometry::new(Stamp::from_secs_f64(1e3), 0.1, 0.0));
            let _ = map.on_action(&TopologicalAction {
                stamp: Stamp(1), kind: ActionKind::CreateNode, src_id: 0, dest_id: 99, relative_rad: 0.0,
            });
        }
        assert_eq!(std::fs::read(&path).unwrap(), bytes, "load never modifies the file");
    }
}

#[test]
fn the_corpus_reads_except_the_refused_case() {
    for (k, c) in corpus().iter().enumerate() {
        let text = String::from_utf8_lossy(c);
        let r = g2o::read(c.as_slice());
        if text.contains("negative information") {
            assert_eq!(
                r.unwrap_err().to_string(),
                "g2o line 4: EDGE_SE2 0 1: information matrix is not positive definite (leading 1×1 minor = -1)"
            );
        } else {
            assert!(r.is_ok(), "corpus file {k}: {r:?}");
        }
    }
}
