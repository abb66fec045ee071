//! Throughput of the attractor on an iRat-sized stream: 16 658 odometry samples and one view template
//! per sample (~16 min at ~17 Hz), revisiting 300 views along a 30 m loop driven ~5 times.
//!
//! Run: `cargo bench -p cogmap-attractor`. Prints the time per odometry sample and per view template,
//! and as a baseline the time of the odometry-only run in the same process.
use cogmap_attractor::{Attractor, Params};
use cogmap_core::{Odometry, Stamp, ViewTemplate};
use std::hint::black_box;
use std::time::Instant;

const SAMPLES: usize = 16_658;
const DT: f64 = 1.0 / 17.5;

fn odometry(k: usize) -> Odometry {
    Odometry::new(Stamp::from_secs_f64(k as f64 * DT), 0.15, 0.03)
}

fn main() {
    let t0 = Instant::now();
    let mut a = Attractor::new(Params::default(), cogmap_core::OdometryParams::default());
    for k in 0..SAMPLES {
        black_box(a.on_odometry(&odometry(k)));
    }
    let odo_only = t0.elapsed();

    let t0 = Instant::now();
    let mut a = Attractor::new(Params::default(), cogmap_core::OdometryParams::default());
    let mut actions = 0usize;
    for k in 0..SAMPLES {
        a.on_odometry(&odometry(k));
        let s = 0.15 * k as f64 * DT;
        let id = ((s % 30.0) / 0.1) as u32;
        let vt = ViewTemplate { stamp: Stamp::from_secs_f64(k as f64 * DT), id, relative_rad: 0.0 };
        actions += usize::from(a.on_view_template(&vt).is_some());
    }
    let full = t0.elapsed();
    let per = |d: std::time::Duration| d.as_secs_f64() * 1e6 / SAMPLES as f64;
    println!("odometry only:        {:8.3} µs/sample ({SAMPLES} samples, {:?})", per(odo_only), odo_only);
    println!("odometry + template:  {:8.3} µs/sample ({:?})", per(full), full);
    println!(
        "  {} experiences, {} templates, {actions} actions; {:.0}× faster than real time; ratio to odometry-only {:.1}",
        a.experiences().len(),
        a.template_count(),
        SAMPLES as f64 * DT / full.as_secs_f64(),
        full.as_secs_f64() / odo_only.as_secs_f64()
    );
}
