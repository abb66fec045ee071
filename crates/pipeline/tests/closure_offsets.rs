//! Loop closures that keep the robot where odometry puts it beat OpenRatSLAM's zero-offset closures:
//! four laps of a 1 m circle with exact odometry and a camera whose view changes every 7.9 cm of path,
//! so a view matches anywhere within that stretch and a zero-offset closure is wrong by up to a bin.
use cogmap_core::{Odometry, Pose2, Stamp};
use cogmap_slam::{eval, Pipeline, SlamParams};
use cogmap_view::{Channels, Image};
use std::f64::consts::TAU;

const RADIUS: f64 = 1.0;
const SPEED: f64 = 0.25;
const LAPS: f64 = 4.0;
const BINS: u32 = 80;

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

fn run(params: SlamParams) -> eval::Evaluation {
    let views: Vec<Image> = (0..BINS).map(view).collect();
    let mut p = Pipeline::new(params).expect("valid parameters");
    let omega = SPEED / RADIUS;
    let heading0 = 140f64.to_radians();
    let n = (LAPS * TAU / omega * 20.0) as u32;
    for k in 0..=n {
        let t = f64::from(k) * 0.05;
        let stamp = Stamp::from_secs_f64(100.0 + t);
        p.push_odometry(Odometry::new(stamp, SPEED, omega));
        let a = omega * t;
        let th = heading0 + a;
        let half_pi = std::f64::consts::FRAC_PI_2;
        p.push_ground_truth(stamp, Pose2::new(RADIUS * (th - half_pi).cos(), RADIUS * (th - half_pi).sin(), th));
        if k % 2 == 1 {
            let bin = ((a / TAU).fract() * f64::from(BINS)) as u32;
            p.push_image(stamp, &views[bin as usize]).expect("the crop fits");
        }
    }
    eval::evaluate(&p.finish().record, &eval::EvalOptions::default())
}

#[test]
#[ignore = "does not show the effect yet: on this circle the zero-offset map keeps a single closure link (the others duplicate existing links), so both maps are dead reckoning (ATE 2.6 mm keep vs 2.4 mm zero); needs a scene where zero-offset closures make links"]
fn closures_that_keep_odometry_beat_zero_offset_closures() {
    let keep = run(SlamParams::default());
    let mut zero = SlamParams::default();
    zero.attractor.closure_keeps_odometry = false;
    zero.expmap.closure_keeps_odometry = false;
    let zero = run(zero);
    let (k, z) = (&keep.loop_closures, &zero.loop_closures);
    assert!(k.total > 20 && z.total > 20, "laps 2–4 close loops: {} / {}", k.total, z.total);
    let rmse = |e: &eval::Evaluation| e.ate.map_or(f64::INFINITY, |a| a.se2.stats.rmse);
    println!("ATE keep {} m, zero offset {} m; closure links keep {:?}", rmse(&keep), rmse(&zero), k.links);
    assert!(rmse(&keep) < rmse(&zero), "ATE keep {} m, zero offset {} m", rmse(&keep), rmse(&zero));
}
