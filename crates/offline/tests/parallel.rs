//! Views prepared ahead on worker threads give exactly the single-threaded run, and a damaged bag is reported
//! naming the bag in both modes.
#![allow(clippy::unwrap_used)] // tests on a bag they make themselves

use cogmap_offline::{run_bag, BagRun, RunOptions};
use cogmap_pipeline::SlamParams;
use cogmap_view::ViewMatch;
use std::path::Path;

fn bag(dir: &Path, seconds: f64) -> std::path::PathBuf {
    let path = dir.join("short.bag");
    let config = cogmap_sim::SimConfig { duration_s: seconds, seed: 3, ..cogmap_sim::SimConfig::default() };
    cogmap_sim::simulate(&config, &path, |_, _| {}).unwrap();
    path
}

fn run(path: &Path, workers: usize, look_ahead: usize, batch: usize) -> BagRun {
    let options = RunOptions { workers, look_ahead, batch, ..RunOptions::default() };
    let mut reports = 0;
    let run = run_bag(path, SlamParams::default(), &options, |_| reports += 1).unwrap();
    assert!(reports >= 1);
    run
}

#[test]
fn parallel_preparation_is_bit_identical_to_sequential() {
    let dir = tempfile::tempdir().unwrap();
    let path = bag(dir.path(), 60.0);
    let sequential = run(&path, 0, 1, 1);
    let s = &sequential.result;
    assert!(s.summary.counts.images > 500, "{:?}", s.summary.counts);
    assert!(s.summary.counts.templates > 10 && s.summary.counts.experiences > 10, "{:?}", s.summary.counts);
    assert_eq!(sequential.skipped, 0, "{:?}", sequential.first_skipped);
    // batches of 1, of the default 16, and of 7 (which do not divide the message count)
    for (workers, look_ahead, batch) in [(1, 64, 16), (2, 3, 1), (3, 1, 7), (2, 64, 7)] {
        let p = run(&path, workers, look_ahead, batch);
        let r = &p.result;
        assert_eq!(r.summary.counts, s.summary.counts, "{workers} workers");
        assert_eq!(r.summary.view, s.summary.view, "{workers} workers");
        assert_eq!(r.record, s.record, "{workers} workers: map, phases, actions or ground truth differ");
        assert_eq!(r.g2o, s.g2o, "{workers} workers");
        assert_eq!(r.snapshots, s.snapshots, "{workers} workers");
        assert_eq!((p.skipped, &p.first_skipped), (sequential.skipped, &sequential.first_skipped));
    }
}

/// The view matches themselves, through the split API on threads, against the one-call path.
#[test]
fn prepared_views_on_threads_give_the_same_view_matches() {
    use cogmap_bag::BagReader;
    use cogmap_msgs::sensor_msgs::CompressedImage;
    use cogmap_view::{LocalViewCells, Params};
    let dir = tempfile::tempdir().unwrap();
    let path = bag(dir.path(), 20.0);
    let reader = BagReader::open(&path).unwrap();
    let images: Vec<CompressedImage> =
        reader.messages(&[cogmap_sim::CAMERA_TOPIC]).map(|m| m.unwrap().decode::<CompressedImage>().unwrap()).collect();
    let mut direct = LocalViewCells::new(Params::default()).unwrap();
    let expected: Vec<ViewMatch> =
        images.iter().map(|i| direct.observe_compressed(&i.format, &i.data).unwrap()).collect();
    let mut split = LocalViewCells::new(Params::default()).unwrap();
    let halves = images.split_at(images.len() / 2);
    let prepared: Vec<_> = std::thread::scope(|s| {
        let jobs = [halves.0, halves.1].map(|part| {
            let mut preparer = split.preparer();
            s.spawn(move || part.iter().map(|i| preparer.compressed(&i.format, &i.data).unwrap()).collect::<Vec<_>>())
        });
        jobs.into_iter().flat_map(|j| j.join().unwrap()).collect()
    });
    let got: Vec<ViewMatch> = prepared.iter().map(|v| split.observe_prepared(v).unwrap()).collect();
    assert_eq!(got.len(), images.len());
    assert!(got.iter().filter(|m| !m.is_new).count() > got.len() / 2, "most views are recognised");
    assert_eq!(got, expected);
}

#[test]
fn a_cut_bag_is_reported_naming_it_in_both_modes() {
    let dir = tempfile::tempdir().unwrap();
    let path = bag(dir.path(), 20.0);
    let bytes = std::fs::read(&path).unwrap();
    let cut = dir.path().join("cut.bag");
    std::fs::write(&cut, &bytes[..bytes.len() * 2 / 3]).unwrap();
    for workers in [0, 2] {
        let options = RunOptions { workers, ..RunOptions::default() };
        let run = run_bag(&cut, SlamParams::default(), &options, |_| {}).unwrap();
        let e = run.read_error.expect("the damage is reported");
        assert!(e.to_string().contains("cut.bag"), "{workers} workers: {e}");
        assert!(run.result.summary.counts.images > 100, "{workers} workers: what came before the damage is used");
    }
    let e = run_bag(&dir.path().join("missing.bag"), SlamParams::default(), &RunOptions::default(), |_| {});
    assert!(e.unwrap_err().to_string().contains("missing.bag"));
}
