//! What a user sees for bad data and faults, through the real binary: one test per class of the README's
//! Reliability table (README, "Bad data is refused, counted or reported").
#![allow(clippy::unwrap_used)] // tests on files they make themselves
use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::sync::OnceLock;

fn cogmap(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_cogmap")).args(args).output().expect("the cogmap binary runs")
}

fn text(o: &Output) -> (String, String) {
    (String::from_utf8_lossy(&o.stdout).into_owned(), String::from_utf8_lossy(&o.stderr).into_owned())
}

fn ok(args: &[&str]) -> (String, String) {
    let o = cogmap(args);
    assert!(o.status.success(), "cogmap {args:?} failed: {:?}", text(&o));
    text(&o)
}

fn fails(args: &[&str]) -> String {
    let o = cogmap(args);
    assert_eq!(o.status.code(), Some(1), "cogmap {args:?} should fail: {:?}", text(&o));
    text(&o).1
}

/// A 20 s synthetic bag and a run of it, made once per test binary.
fn fixture() -> &'static (tempfile::TempDir, PathBuf, PathBuf) {
    static F: OnceLock<(tempfile::TempDir, PathBuf, PathBuf)> = OnceLock::new();
    F.get_or_init(|| {
        let dir = tempfile::tempdir().unwrap();
        let bag = dir.path().join("short.bag");
        let run = dir.path().join("run");
        ok(&["simulate", "--duration", "20", "--seed", "3", "--out", s(&bag)]);
        ok(&["run", s(&bag), "--out", s(&run), "--no-figures"]);
        (dir, bag, run)
    })
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

fn copy_run(to: &Path) {
    std::fs::create_dir_all(to).unwrap();
    for e in std::fs::read_dir(&fixture().2).unwrap() {
        let e = e.unwrap();
        std::fs::copy(e.path(), to.join(e.file_name())).unwrap();
    }
}

#[test]
fn the_rejected_counts_are_printed() {
    let dir = tempfile::tempdir().unwrap();
    let (out, _) = ok(&["run", s(&fixture().1), "--out", s(&dir.path().join("r")), "--no-figures"]);
    assert!(out.contains("rejected: 0 of ") && out.contains(" odometry samples (attractor; map 0 of "), "{out}");
}

#[test]
fn an_earlier_run_is_refused_without_force_and_cleared_with_it() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("run");
    copy_run(&out);
    std::fs::write(out.join("fig2_local_vs_global.png"), b"stale").unwrap();
    std::fs::write(out.join("evaluation.json"), b"{}").unwrap();
    std::fs::write(out.join("notes.txt"), b"mine").unwrap();
    let err = fails(&["run", s(&fixture().1), "--out", s(&out), "--no-figures"]);
    assert!(
        err.contains("holds files of an earlier run") && err.contains("evaluation.json") && err.contains("--force"),
        "{err}"
    );
    assert_eq!(std::fs::read(out.join("evaluation.json")).unwrap(), b"{}", "nothing touched");
    ok(&["run", s(&fixture().1), "--out", s(&out), "--no-figures", "--force"]);
    assert!(!out.join("fig2_local_vs_global.png").exists() && !out.join("evaluation.json").exists());
    assert!(out.join("links.csv").exists() && out.join("notes.txt").exists(), "other files are left alone");
}

/// A full disk (here: a file-size limit, so writes fail with EFBIG) leaves no truncated file that looks valid.
#[test]
fn a_full_disk_leaves_no_truncated_outputs() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("full");
    for blocks in [2, 24] {
        let script = format!(
            "trap '' XFSZ; ulimit -f {blocks}; exec {} run {} --out {} --no-figures --force",
            env!("CARGO_BIN_EXE_cogmap"),
            s(&fixture().1),
            s(&out)
        );
        let o = Command::new("bash").args(["-c", &script]).output().unwrap();
        let (_, err) = text(&o);
        assert_eq!(o.status.code(), Some(1), "{blocks} KiB: {err}");
        assert!(err.contains("File too large"), "{err}");
        let left: Vec<String> =
            std::fs::read_dir(&out).unwrap().map(|e| e.unwrap().file_name().to_string_lossy().into_owned()).collect();
        assert!(left.is_empty(), "{blocks} KiB: left behind {left:?}");
    }
}

#[test]
fn a_missing_topic_fails_unless_lenient() {
    let dir = tempfile::tempdir().unwrap();
    let bag = dir.path().join("still.bag");
    // a bag of the pose topic only: no camera, no odometry
    let reader = cogmap_bag::BagReader::open(&fixture().1).unwrap();
    let mut w = cogmap_bag::BagWriter::create(&bag, cogmap_bag::Compression::None).unwrap();
    let c = w.add_connection::<cogmap_msgs::geometry_msgs::PoseStamped>("/overhead/pose").unwrap();
    for m in reader.messages(&["/overhead/pose"]) {
        let m = m.unwrap();
        w.write(c, m.time, &m.decode::<cogmap_msgs::geometry_msgs::PoseStamped>().unwrap()).unwrap();
    }
    w.finish().unwrap();
    let err = fails(&["run", s(&bag), "--out", s(&dir.path().join("a")), "--no-figures"]);
    assert!(err.contains("warning: no camera messages") && err.contains("warning: no odometry messages"), "{err}");
    assert!(err.contains("2 input problem(s)") && err.contains("--lenient"), "{err}");
    let (_, err) = ok(&["run", s(&bag), "--out", s(&dir.path().join("b")), "--no-figures", "--lenient"]);
    assert!(err.contains("warning: no camera messages"), "{err}");
}

#[test]
fn a_truncated_bag_gives_outputs_says_what_was_lost_and_fails() {
    let dir = tempfile::tempdir().unwrap();
    let bytes = std::fs::read(&fixture().1).unwrap();
    let cut = dir.path().join("cut.bag");
    std::fs::write(&cut, &bytes[..bytes.len() * 99 / 100]).unwrap();
    let out = dir.path().join("cut");
    let err = fails(&["run", s(&cut), "--out", s(&out), "--no-figures"]);
    assert!(err.contains("cut.bag is damaged") && err.contains("% of the file after it"), "{err}");
    let experiences = std::fs::read_to_string(out.join("experiences.csv")).unwrap();
    assert!(experiences.lines().count() > 20, "the run of what was read is written");
    assert!(out.join("summary.json").exists());
}

#[test]
fn each_cause_is_printed_once() {
    let dir = tempfile::tempdir().unwrap();
    let err = fails(&["run", s(&dir.path().join("nope.bag")), "--out", s(&dir.path().join("o"))]);
    assert_eq!(err.matches("No such file or directory").count(), 1, "{err}");
    assert_eq!(err.lines().count(), 1, "{err}");
}

#[test]
fn optimize_refuses_a_non_positive_definite_information_matrix_and_bad_params() {
    let dir = tempfile::tempdir().unwrap();
    let g2o = dir.path().join("neg.g2o");
    std::fs::write(&g2o, "VERTEX_SE2 0 0 0 0\nVERTEX_SE2 1 1 0 0\nEDGE_SE2 0 1 1 0 0 -1 0 0 -1 0 -1\n").unwrap();
    let err = fails(&["optimize", s(&g2o)]);
    assert!(err.contains("neg.g2o: g2o line 3: EDGE_SE2 0 1: information matrix is not positive definite"), "{err}");
    let good = dir.path().join("good.g2o");
    std::fs::write(&good, "VERTEX_SE2 0 0 0 0\nVERTEX_SE2 1 1 0 0\nEDGE_SE2 0 1 1 0 0 1 0 0 1 0 1\n").unwrap();
    let params = dir.path().join("p.json");
    std::fs::write(&params, r#"{"huber_delta": -0.5}"#).unwrap();
    let err = fails(&["optimize", s(&good), "--params", s(&params)]);
    assert!(err.contains("p.json: expmap parameter huber_delta = -0.5 must be finite and ≥ 0 (0 = off)"), "{err}");
    std::fs::write(&params, r#"{"max_solve_seconds": -1}"#).unwrap();
    let err = fails(&["optimize", s(&good), "--params", s(&params)]);
    assert!(err.contains("p.json: expmap parameter max_solve_seconds = -1 must be finite and > 0"), "{err}");
    let err = fails(&["optimize", s(&good), "--check-chi2", "0"]);
    assert!(err.contains("--check-chi2 0 must be finite and > 0"), "{err}");
    let yaml = dir.path().join("p.yaml");
    std::fs::write(&yaml, "expmap:\n  huber_delta: -1\n").unwrap();
    let err = fails(&["run", s(&fixture().1), "--config", s(&yaml), "--out", s(&dir.path().join("o"))]);
    assert!(err.contains("p.yaml: key `expmap.huber_delta`: -1 must be finite and ≥ 0 (0 = off)"), "{err}");
}

#[test]
fn evaluate_refuses_nan_poses_missing_link_ends_and_duplicate_ids() {
    let dir = tempfile::tempdir().unwrap();
    let edit = |name: &str, file: &str, f: &dyn Fn(&str) -> String| {
        let d = dir.path().join(name);
        copy_run(&d);
        let t = std::fs::read_to_string(d.join(file)).unwrap();
        std::fs::write(d.join(file), f(&t)).unwrap();
        d
    };
    let nan = edit("nan", "experiences.csv", &|t| {
        let mut lines: Vec<String> = t.lines().map(String::from).collect();
        let mut f: Vec<&str> = lines[3].split(',').collect();
        f[2] = "NaN";
        lines[3] = f.join(",");
        lines.join("\n") + "\n"
    });
    let err = fails(&["evaluate", s(&nan)]);
    assert!(err.contains("experiences.csv:4: column 3: \"NaN\" is not a finite number"), "{err}");
    let dup = edit("dup", "experiences.csv", &|t| {
        let second = t.lines().nth(1).unwrap().to_string();
        format!("{t}{second}\n")
    });
    let err = fails(&["evaluate", s(&dup)]);
    assert!(err.contains("experiences.csv") && err.contains("experience 0 already defined on line 2"), "{err}");
    let missing = edit("missing", "links.csv", &|t| format!("{t}0,99999,0.1,0,0,0.1,false,false\n"));
    let err = fails(&["evaluate", s(&missing)]);
    assert!(err.contains("links.csv") && err.contains("names experience 99999"), "{err}");
}

#[test]
fn bag_info_reports_a_corrupt_chunk() {
    let dir = tempfile::tempdir().unwrap();
    let mut bytes = std::fs::read(&fixture().1).unwrap();
    let bag = dir.path().join("bad.bag");
    let info = cogmap_bag::BagReader::open(&fixture().1).unwrap().info();
    let chunk = &info.chunks[info.chunks.len() / 2];
    let at = usize::try_from(chunk.offset + chunk.compressed_size / 2).unwrap();
    for b in &mut bytes[at..at + 64] {
        *b ^= 0xA5;
    }
    std::fs::write(&bag, &bytes).unwrap();
    let o = cogmap(&["bag", "info", s(&bag)]);
    let (out, err) = text(&o);
    assert_eq!(o.status.code(), Some(1), "{out}\n{err}");
    assert!(out.contains("topics:") && err.contains("bad.bag: damaged:") && err.contains("messages readable"), "{err}");
    let (out, _) = ok(&["bag", "info", s(&fixture().1)]);
    assert!(out.contains("verified:     all "), "{out}");
}
