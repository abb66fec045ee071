//! World coherence with and without the map's scale: a code that follows a map which is the world
//! scaled by 0.92 (the iRat odometry's distance scale) is coherent against the map and against the
//! world once the scale is fitted, but not against the world rigidly aligned.
use cogmap_attractor::Lattice;
use cogmap_core::{Pose2, Stamp};
use cogmap_eval::{evaluate, EvalOptions};
use cogmap_pipeline::{Experience, GroundTruthSample, NeuralFrame, PhaseRecord, RunRecord};

fn run_record(scale: f64) -> RunRecord {
    let truth = |t: f64| Pose2::new(1.5 * (0.05 * t).sin(), 0.9 * (0.1 * t).sin(), 0.1 * t);
    let ground_truth = (0..=4000)
        .map(|i| {
            let t = f64::from(i) * 0.05;
            GroundTruthSample { stamp: Stamp::from_secs_f64(1000.0 + t), pose: truth(t) }
        })
        .collect();
    let frame = NeuralFrame { grid_spacing_m: 0.5, theta_rot_rad: 0.0, lattice: Lattice::Square };
    let (mut experiences, mut phases) = (Vec::new(), Vec::new());
    for id in 0..390u32 {
        let t = 0.25 + f64::from(id) * 0.5;
        let g = truth(t);
        let pose = Pose2::new(scale * g.x + 0.3, scale * g.y - 0.2, g.theta);
        experiences.push(Experience { id, stamp: Stamp::from_secs_f64(1000.0 + t), pose, created: pose });
        let grid = frame.lattice.wrap(frame.phase_of(pose.x, pose.y));
        let hd = cogmap_core::angle::wrap_2pi(pose.theta);
        let modules = Vec::new();
        phases.push(PhaseRecord {
            id,
            hd_created: hd,
            grid_created: grid,
            hd_corrected: hd,
            grid_corrected: grid,
            modules,
        });
    }
    RunRecord { experiences, ground_truth, phases, neural: Some(frame), ..RunRecord::default() }
}

#[test]
fn the_scale_fitted_world_coherence_removes_the_distance_scale_alone() {
    let grid = |scale: f64| {
        let e = evaluate(&run_record(scale), &EvalOptions::default());
        let c = e.coherence.expect("phases and a frame");
        let (world, scaled) = (c.world.expect("ground truth"), c.world_scaled.expect("ground truth"));
        (c.map.corrected.grid_rad, world.corrected.grid_rad, scaled.corrected.grid_rad)
    };
    let (map, world, scaled) = grid(0.92);
    assert!(map < 1e-9, "the phases follow the map: {map}");
    assert!(world > 0.5, "8 % of scale over a 3 m path is many centimetres of phase: {world}");
    assert!(scaled < 1e-6, "fitting the scale leaves nothing: {scaled}");
    // at the right scale both agree, and both are zero
    let (_, world, scaled) = grid(1.0);
    assert!(world < 1e-6 && scaled < 1e-6, "{world} {scaled}");
}
