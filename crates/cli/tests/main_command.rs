//! The README's main command, `cogmap run`, on a short synthetic bag: the map, the run files and the
//! figures one run makes, through the real binary.
use std::path::Path;
use std::process::Command;

fn cogmap(args: &[&str]) -> std::process::Output {
    let out = Command::new(env!("CARGO_BIN_EXE_cogmap")).args(args).output().expect("the cogmap binary runs");
    assert!(
        out.status.success(),
        "cogmap {args:?} failed: {}\n{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    out
}

/// Width and height from a PNG's IHDR chunk, after checking the signature.
fn png_size(path: &Path) -> (u32, u32) {
    let bytes = std::fs::read(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n", "{} is not a PNG", path.display());
    assert_eq!(&bytes[12..16], b"IHDR");
    let word = |i: usize| u32::from_be_bytes(bytes[i..i + 4].try_into().expect("a 4-byte slice"));
    (word(16), word(20))
}

#[test]
fn run_writes_the_map_the_run_files_and_the_figures() {
    let dir = tempfile::tempdir().unwrap();
    let bag = dir.path().join("short.bag");
    let out = dir.path().join("run");
    let (bag_s, out_s) = (bag.to_str().unwrap(), out.to_str().unwrap());
    cogmap(&["simulate", "--duration", "40", "--seed", "3", "--out", bag_s]);
    let stdout = String::from_utf8(cogmap(&["run", bag_s, "--out", out_s]).stdout).unwrap();
    assert!(stdout.contains("ATE optimised"), "{stdout}");

    for f in ["map.g2o", "experiences.csv", "links.csv", "actions.csv", "phases.csv", "ground_truth.csv"] {
        let text = std::fs::read_to_string(out.join(f)).unwrap_or_else(|e| panic!("{f}: {e}"));
        assert!(text.lines().count() > 10, "{f} has {} lines", text.lines().count());
    }
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    let images = summary["counts"]["images"].as_u64().unwrap();
    assert!((700..=740).contains(&images), "40 s at ~18 Hz, got {images} images");
    assert!(summary["counts"]["experiences"].as_u64().unwrap() > 50, "{}", summary["counts"]);

    // One run makes Figs. 2, 4 and 6 and the map against ground truth; Figs. 3 and 5 need `cogmap figures`.
    for (f, panels) in [("fig2_local_vs_global.png", 4), ("fig4_phases.png", 8), ("fig6_evolution.png", 4)] {
        let (w, h) = png_size(&out.join(f));
        assert!(w >= 480 * 2 && h >= 420 * (panels / 2), "{f} is {w}×{h}");
    }
    assert!(png_size(&out.join("map_vs_ground_truth.png")).0 >= 480 * 2);
    assert!(!out.join("fig3_no_loop_vs_closed_loop.png").exists());

    // --no-figures leaves them out.
    let bare = dir.path().join("bare");
    cogmap(&["run", bag_s, "--out", bare.to_str().unwrap(), "--no-figures"]);
    assert!(bare.join("map.g2o").exists() && !bare.join("fig2_local_vs_global.png").exists());

    // `cogmap evaluate` writes the calibration it measured against the run's overhead pose: the irat
    // preset's odometry reads distance 8 % short (1/0.92 = 1.087), and the file loads over the defaults.
    cogmap(&["evaluate", out_s]);
    let calibration = out.join("calibration.yaml");
    let text = std::fs::read_to_string(&calibration).unwrap();
    let scale: f64 = text
        .lines()
        .find_map(|l| l.trim().strip_prefix("distance_scale: "))
        .and_then(|v| v.parse().ok())
        .unwrap_or_else(|| panic!("no distance_scale in {text}"));
    assert!((1.06..=1.11).contains(&scale), "distance scale {scale}");
    assert!(text.contains("link_sigma_xy_m: 0.00"), "{text}");
    let calibrated = dir.path().join("calibrated");
    let args = ["run", bag_s, "--config", calibration.to_str().unwrap(), "--no-figures", "--out"];
    cogmap(&[&args[..], &[calibrated.to_str().unwrap()]].concat());
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(calibrated.join("summary.json")).unwrap()).unwrap();
    assert_eq!(summary["params"]["odometry"]["distance_scale"].as_f64(), Some(scale));
}
