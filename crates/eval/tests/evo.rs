//! Cross-check of cogmap's ATE against evo (`evo_ape tum gt.tum est.tum --align [--correct_scale]`).
//!
//! The test makes a Python venv with evo on first use (`<target>/evo-venv`, or `$COGMAP_EVO_VENV`),
//! exports a run's experience trajectory and matched ground truth with
//! [`cogmap_eval::tum_trajectories`], and asserts evo's RMSE, mean and max equal
//! [`cogmap_eval::evaluate`]'s within 1e-6 m. It fails when evo cannot be installed (it needs
//! `python3-venv` and access to PyPI), unless `COGMAP_SKIP_PYPI=1` (the policy: `tests/tools/policy.rs`).
use cogmap_core::{Pose2, Stamp};
use cogmap_eval::{evaluate, tum_trajectories, AteStats, EvalOptions};
use cogmap_pipeline::{Experience, GroundTruthSample, RunRecord};
use std::path::{Path, PathBuf};
use std::process::Command;

#[path = "../../../tests/tools/policy.rs"]
mod policy;

fn venv_dir() -> PathBuf {
    if let Some(dir) = std::env::var_os("COGMAP_EVO_VENV") {
        return PathBuf::from(dir);
    }
    // <target>/debug/deps/evo-<hash> → <target>
    let exe = std::env::current_exe().expect("test executable path");
    let target = exe.ancestors().nth(3).expect("the test binary lives in <target>/<profile>/deps");
    target.join("evo-venv")
}

fn run(cmd: &mut Command) -> String {
    let out = cmd.output().unwrap_or_else(|e| panic!("cannot start {cmd:?}: {e}"));
    assert!(
        out.status.success(),
        "{cmd:?} failed ({}):\n{}\n{}",
        out.status,
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8_lossy(&out.stdout).into_owned()
}

/// The venv's bin directory, with evo installed; `None` (skip) when it cannot be installed and
/// `COGMAP_SKIP_PYPI=1`.
fn evo() -> Option<PathBuf> {
    let venv = venv_dir();
    let bin = venv.join("bin");
    if !bin.join("evo_ape").exists() && policy::skip_requested(policy::PYPI) {
        // Skipping is asked for: try once, quietly, and skip (loudly) if it fails.
        let made = Command::new("python3").args(["-m", "venv"]).arg(&venv).output().is_ok_and(|o| o.status.success())
            && Command::new(bin.join("pip"))
                .args(["install", "--quiet", "--disable-pip-version-check", "evo"])
                .output()
                .is_ok_and(|o| o.status.success());
        if !policy::available("evo from PyPI (python3 -m venv, pip install evo)", policy::PYPI, made) {
            return None;
        }
    }
    if !bin.join("evo_ape").exists() {
        eprintln!("evo test: creating {} and installing evo from PyPI", venv.display());
        run(Command::new("python3").args(["-m", "venv"]).arg(&venv));
        run(Command::new(bin.join("pip")).args(["install", "--quiet", "--disable-pip-version-check", "evo"]));
        assert!(bin.join("evo_ape").exists(), "pip installed evo but there is no {}", bin.join("evo_ape").display());
    }
    Some(bin)
}

/// evo's APE statistics from a `--save_results` zip.
fn evo_stats(bin: &Path, zip: &Path) -> (f64, f64, f64) {
    let script = "import json, sys, zipfile\n\
                  s = json.loads(zipfile.ZipFile(sys.argv[1]).read('stats.json'))\n\
                  print(repr(s['rmse']), repr(s['mean']), repr(s['max']))";
    let out = run(Command::new(bin.join("python")).args(["-c", script]).arg(zip));
    let v: Vec<f64> = out.split_whitespace().map(|x| x.parse().expect("a float from evo")).collect();
    (v[0], v[1], v[2])
}

/// A run on a drifting figure-eight: experiences every 0.5 s whose map is the truth rotated,
/// shifted, scaled by 0.93 and bent by a slowly growing error; ground truth at 20 Hz.
fn run_record() -> RunRecord {
    let truth = |t: f64| Pose2::new(2.0 * (0.05 * t).sin(), 1.2 * (0.1 * t).sin(), 0.1 * t);
    let ground_truth = (0..=4000)
        .map(|i| {
            let t = f64::from(i) * 0.05;
            GroundTruthSample { stamp: Stamp::from_secs_f64(1000.0 + t), pose: truth(t) }
        })
        .collect();
    let (s, c) = 0.7f64.sin_cos();
    let experiences = (0..390)
        .map(|i| {
            let t = 0.25 + f64::from(i) * 0.5; // between ground-truth samples: interpolated
            let g = truth(t);
            let (bx, by) = (0.02 * t.sqrt() * (0.3 * t).cos(), 0.01 * (0.17 * t).sin() * t.sqrt());
            let (x, y) = (0.93 * (c * g.x - s * g.y) + 3.0 + bx, 0.93 * (s * g.x + c * g.y) - 1.0 + by);
            let pose = Pose2::new(x, y, g.theta + 0.7);
            Experience { id: i, stamp: Stamp::from_secs_f64(1000.0 + t), pose, created: pose }
        })
        .collect();
    RunRecord { experiences, ground_truth, ..RunRecord::default() }
}

fn assert_same(name: &str, ours: &AteStats, evo: (f64, f64, f64)) {
    eprintln!(
        "{name}: cogmap rmse {:.9} mean {:.9} max {:.9}; evo {:.9} {:.9} {:.9}",
        ours.rmse, ours.mean, ours.max, evo.0, evo.1, evo.2
    );
    assert!((ours.rmse - evo.0).abs() < 1e-6, "{name} rmse: cogmap {} vs evo {}", ours.rmse, evo.0);
    assert!((ours.mean - evo.1).abs() < 1e-6, "{name} mean: cogmap {} vs evo {}", ours.mean, evo.1);
    assert!((ours.max - evo.2).abs() < 1e-6, "{name} max: cogmap {} vs evo {}", ours.max, evo.2);
}

#[test]
fn ate_equals_evo_ape_with_se2_and_sim2_alignment() {
    let Some(bin) = evo() else { return };
    let record = run_record();
    let options = EvalOptions::default();
    let ate = evaluate(&record, &options).ate.expect("ground truth covers the run");
    assert_eq!(ate.se2.stats.n, 390);
    assert!(ate.se2.stats.rmse > 0.05, "the test needs a visible error: {}", ate.se2.stats.rmse);
    assert!((ate.sim2.transform.scale - 1.0 / 0.93).abs() < 0.02, "scale {}", ate.sim2.transform.scale);

    let dir = tempfile::tempdir().expect("temp dir");
    let (est, gt) = tum_trajectories(&record, &options);
    std::fs::write(dir.path().join("est.tum"), est).expect("write est.tum");
    std::fs::write(dir.path().join("gt.tum"), gt).expect("write gt.tum");
    for (name, extra, ours) in
        [("SE(2)", &[][..], &ate.se2.stats), ("Sim(2)", &["--correct_scale"][..], &ate.sim2.stats)]
    {
        let zip = dir.path().join(format!("{}.zip", extra.len()));
        run(Command::new(bin.join("evo_ape"))
            .current_dir(dir.path())
            .env("MPLBACKEND", "Agg")
            .args(["tum", "gt.tum", "est.tum", "--align", "--no_warnings"])
            .args(extra)
            .arg("--save_results")
            .arg(&zip));
        assert_same(name, ours, evo_stats(&bin, &zip));
    }
}
