//! The offline pipeline on a small synthetic run: three laps of a 1 m circle with drifting odometry and a
//! camera whose view depends only on the true place. The result must not depend on anything but the
//! header stamps: two runs give identical maps and phases, and so does a run whose images arrive late
//! (as they do from a local view node on ROS).
use cogmap_core::{Odometry, Pose2, Stamp};
use cogmap_eval as eval;
use cogmap_pipeline::{Pipeline, RunResult, SlamParams};
use cogmap_view::{Channels, Image};
use std::f64::consts::TAU;

const RADIUS: f64 = 1.0;
const SPEED: f64 = 0.25;
const LAPS: f64 = 3.0;
const BINS: u32 = 80;

enum Msg {
    Odom(Odometry),
    Image(Stamp, u32),
    Truth(Stamp, Pose2),
}

/// The camera image at place `bin`: vertical bands of pseudo-random grey, a different set per place.
fn view(bin: u32) -> Image {
    let band = |x: u32| {
        let mut h = (u64::from(bin) << 32 | u64::from(x / 8)).wrapping_mul(0x9E37_79B9_7F4A_7C15);
        h ^= h >> 29;
        (h % 200) as u8 + 20
    };
    let row: Vec<u8> = (0..416).map(band).collect();
    Image::new(416, 240, Channels::Mono, row.repeat(240)).expect("416×240 mono")
}

/// The messages in bag order, images delayed by `image_delay_s` of bag time (stamps unchanged).
fn messages(image_delay_s: f64) -> Vec<(f64, Msg)> {
    let omega = SPEED / RADIUS;
    let duration = LAPS * TAU / omega;
    let heading0 = 140f64.to_radians();
    let mut out = Vec::new();
    let n = (duration * 20.0) as u32;
    for k in 0..=n {
        let t = f64::from(k) * 0.05;
        let stamp = Stamp::from_secs_f64(100.0 + t);
        // Odometry 3 % long, yaw rate 4 % high plus a bias.
        out.push((t, Msg::Odom(Odometry::new(stamp, SPEED * 1.03, omega * 1.04 + 0.01))));
        let a = omega * t;
        let th = heading0 + a;
        let truth = Pose2::new(
            RADIUS * (th - std::f64::consts::FRAC_PI_2).cos(),
            RADIUS * (th - std::f64::consts::FRAC_PI_2).sin(),
            th,
        );
        out.push((t, Msg::Truth(stamp, truth)));
        if k % 2 == 1 {
            let bin = ((a / TAU).fract() * f64::from(BINS)) as u32;
            out.push((t + image_delay_s, Msg::Image(stamp, bin)));
        }
    }
    out.sort_by(|a, b| a.0.total_cmp(&b.0));
    out
}

fn run(params: SlamParams, image_delay_s: f64) -> RunResult {
    let views: Vec<Image> = (0..BINS).map(view).collect();
    let mut p = Pipeline::new(params).expect("valid parameters");
    for (_, m) in messages(image_delay_s) {
        match m {
            Msg::Odom(o) => p.push_odometry(o),
            Msg::Image(s, bin) => p.push_image(s, &views[bin as usize]).expect("the crop fits"),
            Msg::Truth(s, pose) => p.push_ground_truth(s, pose),
        }
    }
    p.finish()
}

#[test]
fn identical_results_twice_and_whatever_the_image_latency() {
    let a = run(SlamParams::default(), 0.0);
    let b = run(SlamParams::default(), 0.0);
    let late = run(SlamParams::default(), 0.35);
    let c = &a.summary.counts;
    assert_eq!(c.images, 754, "one image per 0.1 s of three laps");
    assert!(c.templates >= 70 && c.templates <= 90, "one template per place: {}", c.templates);
    assert!(c.experiences > 30, "{c:?}");
    assert!(c.loop_closures > 5, "laps 2 and 3 close loops: {c:?}");
    assert_eq!(c.corrections, c.loop_closures, "one correction per CREATE_EDGE");
    assert_eq!(a.record, b.record);
    assert_eq!(a.g2o, b.g2o);
    assert_eq!(a.record.experiences, late.record.experiences, "the map does not depend on image latency");
    assert_eq!(a.record.phases, late.record.phases);
    assert_eq!(a.record.actions, late.record.actions);
    assert!(late.summary.attractor.templates.late == 0 && late.summary.map.actions.late == 0);
    assert_eq!(a.summary.attractor.corrections_missed, 0);
    // Quarter snapshots: growing maps, the last one the final map.
    let sizes: Vec<usize> = a.snapshots.iter().map(|s| s.experiences.len()).collect();
    assert_eq!(sizes.len(), 0, "no span given: no snapshots");
    let e = eval::evaluate(&a.record, &eval::EvalOptions::default());
    let ate = e.ate.expect("ground truth");
    assert!(ate.se2.stats.rmse < 0.5, "{ate:?}");
}

#[test]
fn without_loop_closure_there_is_no_correction_and_snapshots_cover_the_run() {
    let mut params = SlamParams::default();
    params.attractor.closed_loop = false;
    let views: Vec<Image> = (0..BINS).map(view).collect();
    let msgs = messages(0.0);
    let end = Stamp::from_secs_f64(100.0 + msgs.last().map_or(0.0, |m| m.0));
    let mut p = Pipeline::new(params).expect("valid").with_span(Stamp::from_secs_f64(100.0), end);
    for (_, m) in msgs {
        match m {
            Msg::Odom(o) => p.push_odometry(o),
            Msg::Image(s, bin) => p.push_image(s, &views[bin as usize]).expect("the crop fits"),
            Msg::Truth(s, pose) => p.push_ground_truth(s, pose),
        }
    }
    let r = p.finish();
    assert_eq!((r.summary.counts.loop_closures, r.summary.counts.corrections), (0, 0));
    let fractions: Vec<f64> = r.snapshots.iter().map(|s| s.fraction).collect();
    assert_eq!(fractions, [0.25, 0.5, 0.75, 1.0]);
    let sizes: Vec<usize> = r.snapshots.iter().map(|s| s.experiences.len()).collect();
    assert!(sizes.windows(2).all(|w| w[0] < w[1]), "{sizes:?}");
    assert_eq!(sizes[3], r.record.experiences.len());
    // Uncorrected phases are their creation phases.
    assert!(r.record.phases.iter().all(|p| p.hd_created == p.hd_corrected && p.grid_created == p.grid_corrected));
}
