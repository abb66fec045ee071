//! Loop closures of one revisit that err alike (the robot keeps to one side of the old path) are measured
//! through the revisit's offset vertex (`Params::closure_revisit_offset`): the map keeps the new laps where
//! odometry puts them instead of bending them onto the old one.
use cogmap_core::{angle, ActionKind, Odometry, OdometryParams, Pose2, Stamp, TopologicalAction};
use cogmap_expmap::{aligned_rmse, ExperienceMap, Params, SolveReport};
use std::f64::consts::{FRAC_PI_2, TAU};

/// Radius of the first lap, metres, and its yaw rate (a lap in 20 s).
const RADIUS: f64 = 0.64;
const YAW_RATE: f64 = TAU / 20.0;

/// Three laps of concentric circles with exact odometry: the first of radius `RADIUS`, the second
/// `shift` outside it, the third `shift` inside, each reached by a sideways step (turn, drive, turn back,
/// an experience a second). Lap one makes an experience every second; laps two and three close a loop to
/// lap one's experience at the same angle every second second (one revisit each, its closures all
/// `shift` across the old path) and make an experience in between. Returns the map's aligned position
/// RMSE against the truth, metres, the experiences' poses and every closure's solve report.
fn three_laps(params: Params, shift: f64) -> (f64, Vec<Pose2>, Vec<SolveReport>) {
    let mut map = ExperienceMap::new(params, OdometryParams::default());
    let mut truth = vec![Pose2::new(0.0, 0.0, 0.0)];
    let mut robot = Pose2::new(0.0, 0.0, 0.0);
    let mut t = 0.0;
    let stamp = |t: f64| Stamp::from_secs_f64(100.0 + t);
    let act =
        |t: f64, kind, src_id, dest_id| TopologicalAction { stamp: stamp(t), kind, src_id, dest_id, relative_rad: 0.0 };
    map.on_odometry(&Odometry::new(stamp(t), 0.0, 0.0));
    map.on_action(&act(t, ActionKind::CreateNode, 0, 0)).expect("first experience");
    let mut reports = Vec::new();
    // one second of twist (v, ω), then a new experience or (with `Some(id)`) a closure to `id`
    let mut second = |map: &mut ExperienceMap, v: f64, omega: f64, close: Option<u32>| {
        for _ in 0..10 {
            t += 0.1;
            map.on_odometry(&Odometry::new(stamp(t), v, omega));
            // the map's own integration (turn, then move): the truth is exactly what odometry says
            robot.theta = angle::wrap_pi(robot.theta + omega * 0.1);
            robot.x += v * 0.1 * robot.theta.cos();
            robot.y += v * 0.1 * robot.theta.sin();
        }
        let current = map.current_experience().expect("a current experience");
        if let Some(id) = close {
            map.on_action(&act(t, ActionKind::CreateEdge, current, id)).expect("closure");
            reports.push(*map.last_solve().expect("a closure optimises"));
        } else {
            let id = map.experiences().len() as u32;
            map.on_action(&act(t, ActionKind::CreateNode, current, id)).expect("experience");
            truth.push(robot);
        }
    };
    for _ in 1..=20 {
        second(&mut map, RADIUS * YAW_RATE, YAW_RATE, None);
    }
    for (lap, step) in [(1.0, shift), (-1.0, -2.0 * shift)] {
        // a sideways step of `step` (outward is to the right of the counter-clockwise path)
        second(&mut map, 0.0, -FRAC_PI_2, None);
        second(&mut map, step, 0.0, None);
        second(&mut map, 0.0, FRAC_PI_2, None);
        let r = RADIUS + lap * shift;
        for j in 1..=20u32 {
            second(&mut map, r * YAW_RATE, YAW_RATE, (j % 2 == 0).then_some(j));
        }
    }
    map.solve_deferred();
    let poses: Vec<Pose2> = map.experiences().iter().map(|e| e.pose).collect();
    assert_eq!(poses.len(), truth.len());
    (aligned_rmse(&poses, &truth), poses, reports)
}

#[test]
fn a_revisit_offset_keeps_laps_that_keep_to_one_side_where_odometry_puts_them() {
    let off = Params::default();
    let on = Params { closure_revisit_offset: true, ..Params::default() };
    let shift = 0.02;
    let (e_off, _, reports) = three_laps(off.clone(), shift);
    let (e_on, poses, reports_on) = three_laps(on.clone(), shift);
    let (e_exact_off, _, _) = three_laps(off, 0.0);
    let (e_exact_on, _, _) = three_laps(on.clone(), 0.0);
    let n = reports.len();
    eprintln!(
        "{n} closures, laps 2 and 3 {shift} m outside / inside lap 1: map RMSE without the offset vertex \
         {e_off:.5} m, with it {e_on:.5} m; laps on one circle {e_exact_off:.5} / {e_exact_on:.5} m"
    );
    assert_eq!(n, 20);
    // measured: 1.39 mm without, 0.30 mm with (odometry at its 2 mm σ a link holds most of the bend)
    assert!(e_off > 0.001, "the closures bend the laps without the offset: {e_off}");
    assert!(e_on < 0.4 * e_off, "with the offset vertex {e_on} m vs without {e_off} m");
    // closures that agree with the old path cost no accuracy through the offset
    assert!(e_exact_on < e_exact_off + 0.001, "{e_exact_on} vs {e_exact_off}");
    // incremental as without offsets: closures solved on the kept factorisation (low-rank updates, no
    // factorisation), and deferral changes nothing (no closure here adds less than defer_tolerance: the map
    // ends where solving every closure at once puts it)
    let warm = reports_on.iter().filter(|r| r.iterations > 0 && r.factorizations == 0).count();
    let deferred = reports_on.iter().filter(|r| r.stopped_at_once()).count();
    eprintln!("with the offset vertex: {warm} low-rank solves, {deferred} deferred, of {n}");
    assert!(warm >= n / 4, "{warm} of {n} closures solved on the kept factorisation");
    let (_, every, _) = three_laps(Params { defer_tolerance: 0.0, ..on }, shift);
    let d = poses.iter().zip(&every).map(|(p, q)| (p.x - q.x).hypot(p.y - q.y)).fold(0.0, f64::max);
    assert!(d < 1e-6, "deferred vs every closure solved: {d} m");
}
