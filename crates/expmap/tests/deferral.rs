//! A loop closure the map defers (`Params::defer_tolerance`) is solved for at the next optimisation
//! that is not deferred or by `ExperienceMap::solve_deferred` at the end, and the map then is the
//! map of solving every closure at once, within the solver's own tolerances.
mod circle;

use circle::{SPEED, YAW_RATE};
use cogmap_core::{OdometryParams, Pose2};
use cogmap_expmap::{ExperienceMap, Params, SolveReport};

/// `seconds` s of laps of a circle ([`circle::laps`]) with odometry noise (a fixed pseudo-random
/// sequence): an experience every second, and from the second lap on a loop closure to the first lap's
/// experience at every second second. Returns the map and the report of every closure's optimisation.
fn laps(params: Params, seconds: u32) -> (ExperienceMap, Vec<SolveReport>) {
    let mut map = ExperienceMap::new(params, OdometryParams::default());
    let mut seed = 12345u64;
    let mut noise = move || {
        seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        (seed >> 11) as f64 / (1u64 << 53) as f64 - 0.5
    };
    let twist = move || (SPEED * (1.0 + 0.2 * noise()), YAW_RATE + 0.2 * noise());
    let mut reports = Vec::new();
    circle::laps(
        &mut map,
        seconds,
        twist,
        |second| second % 2 == 0,
        |map, _, closed| {
            if closed {
                reports.push(*map.last_solve().expect("a closure optimises"));
            }
        },
    );
    (map, reports)
}

fn poses(map: &ExperienceMap) -> Vec<Pose2> {
    map.experiences().iter().map(|e| e.pose).collect()
}

fn largest_distance(a: &[Pose2], b: &[Pose2]) -> f64 {
    a.iter().zip(b).map(|(p, q)| (p.x - q.x).hypot(p.y - q.y)).fold(0.0, f64::max)
}

/// Seconds of six laps.
const RUN: u32 = 120;

#[test]
fn deferred_closures_are_solved_at_the_next_closure_and_the_map_ends_as_if_none_had_waited() {
    let params = Params::default();
    let (deferring, reports) = laps(params.clone(), RUN);
    let (every, every_reports) = laps(Params { defer_tolerance: 0.0, ..params.clone() }, RUN);
    assert!(every_reports.iter().all(|r| !r.stopped_at_once()), "without deferral every closure is solved for");
    let deferred = reports.iter().filter(|r| r.stopped_at_once()).count();
    assert!((3..reports.len() / 4).contains(&deferred), "{deferred} of {} closures deferred", reports.len());
    // a deferred closure adds at most defer_tolerance of the objective to the last solved map's cost, and
    // the next closure solves for both
    let mut last_solved: Option<f64> = None;
    for r in &reports {
        if r.stopped_at_once() {
            let base = last_solved.expect("the first closure is solved for");
            assert!(r.final_cost > base && r.final_cost <= base * (1.0 + params.defer_tolerance), "{r:?} after {base}");
        } else {
            assert!(r.iterations > 0 && r.termination.converged(), "{r:?}");
            last_solved = Some(r.final_cost);
        }
    }
    assert!(!reports.last().unwrap().stopped_at_once(), "the run ends with a solved closure");
    // the same map as solving every closure at once: 1e-10 m measured; the solver's function tolerance
    // (1e-6 of the cost) bounds it at the micrometre
    let d = largest_distance(&poses(&deferring), &poses(&every));
    assert!(d < 1e-6, "largest position difference {d} m");
}

#[test]
fn a_run_that_ends_on_a_deferred_closure_solves_for_it_at_the_end() {
    let params = Params::default();
    let (_, reports) = laps(params.clone(), RUN);
    // the last closure that was deferred: its run, cut right after it
    let k = reports.iter().rposition(|r| r.stopped_at_once()).expect("a deferred closure");
    let seconds = 22 + 2 * k as u32;
    let (mut deferring, cut) = laps(params.clone(), seconds);
    assert_eq!(cut.len(), k + 1);
    assert!(cut[k].stopped_at_once(), "{:?}", cut[k]);
    let (mut every, _) = laps(Params { defer_tolerance: 0.0, ..params }, seconds);
    assert_eq!(every.solve_deferred(), None, "nothing waits without deferral");
    let before = poses(&deferring);
    let flushed = deferring.solve_deferred().expect("the deferred closure is solved for");
    assert!(flushed.iterations > 0 && flushed.termination.converged(), "{flushed:?}");
    assert!(flushed.final_cost < cut[k].final_cost, "{flushed:?} vs {:?}", cut[k]);
    assert_eq!(deferring.solve_deferred(), None, "once");
    let moved = largest_distance(&before, &poses(&deferring));
    let d = largest_distance(&poses(&deferring), &poses(&every));
    eprintln!("flush moved the map by up to {moved:.3e} m; then {d:.3e} m from solving every closure");
    assert!(moved > 10.0 * d, "the flush moved it {moved} m, towards the undeferred map ({d} m)");
    assert!(d < 1e-6, "largest position difference {d} m");
}
