//! A scripted drifting loop: odometry and view templates of a robot driving a 7 m circular loop five
//! times with biased odometry, revisiting the same views every lap. Checks determinism, loop closures on
//! revisits and none on the first lap, that `closed_loop = false` never closes a loop, and that the
//! corrected phases are globally coherent when a (here: perfect) map optimiser corrects the map at every
//! loop closure.
mod common;

// The scripted map snaps the robot onto the matched experience at a closure, as OpenRatSLAM does: the
// attractor runs with OpenRatSLAM's closure behaviour (`OdometryParams::openratslam()`).
use cogmap_attractor::{Attractor, Experience, Params};
use cogmap_core::angle::wrap_pi;
use cogmap_core::{ActionKind, Odometry, Pose2, Stamp, TopologicalAction, ViewTemplate};
use common::{coherence, MiniMap};
use std::f64::consts::TAU;

const DT: f64 = 0.05; // odometry at 20 Hz
const SPEED: f64 = 0.2; // m/s
const LOOP_M: f64 = 7.0;
const LAPS: usize = 5;
const PLACE_M: f64 = 0.1; // one view template per 0.1 m of the loop: 70 views

struct Run {
    actions: Vec<TopologicalAction>,
    edges_per_lap: [usize; LAPS],
    experiences: Vec<Experience>,
    truth: Vec<Pose2>,
    wrong_closures: usize,
    /// Smallest integrator weight of the HD ring and of the grid torus over the run.
    min_w_inte: [f64; 2],
}

fn run(params: Params, correct: bool) -> Run {
    run_with(params, correct, &Scenario::default())
}

/// Odometry error: (scale of v, scale of ω, bias of ω in rad/s).
const ODOM_ERROR: (f64, f64, f64) = (1.02, 0.99, -0.002);

/// What goes wrong in a run.
struct Scenario {
    /// (scale of v, scale of ω, bias of ω in rad/s).
    odom_error: (f64, f64, f64),
    /// See [`MiniMap::gauge_m`].
    gauge_m: f64,
    /// After the first lap, this many of 1000 views report a template of another place.
    false_recalls_per_mille: u64,
}

impl Default for Scenario {
    fn default() -> Self {
        Scenario { odom_error: ODOM_ERROR, gauge_m: 0.0, false_recalls_per_mille: 0 }
    }
}

fn run_with(params: Params, correct: bool, sc: &Scenario) -> Run {
    let ((kv, kw, bw), gauge_m) = (sc.odom_error, sc.gauge_m);
    let mut rng: u64 = 0x9E37_79B9_7F4A_7C15;
    let mut a = Attractor::new(params, cogmap_core::OdometryParams::openratslam());
    let start = Pose2::new(0.0, 0.0, 140f64.to_radians()); // the map's initial heading
    let mut truth = start;
    let mut map = MiniMap::new(start, gauge_m);
    let omega_true = TAU * SPEED / LOOP_M;
    let (v_odo, omega_odo) = (kv * SPEED, kw * omega_true + bw);
    let steps = (LAPS as f64 * LOOP_M / SPEED / DT).round() as usize;
    let mut actions = Vec::new();
    let mut edges_per_lap = [0; LAPS];
    let mut wrong_closures = 0;
    let mut min_w_inte = [f64::INFINITY; 2];
    let mut true_at_exp: Vec<Pose2> = Vec::new();
    a.on_odometry(&Odometry::new(Stamp::from_secs_f64(0.0), v_odo, omega_odo));
    for k in 1..=steps {
        let t = k as f64 * DT;
        truth.theta = wrap_pi(truth.theta + omega_true * DT);
        truth.x += SPEED * DT * truth.theta.cos();
        truth.y += SPEED * DT * truth.theta.sin();
        a.on_odometry(&Odometry::new(Stamp::from_secs_f64(t), v_odo, omega_odo));
        min_w_inte[0] = min_w_inte[0].min(a.hd().integrator.w);
        min_w_inte[1] = min_w_inte[1].min(a.grid()[0].integrator.w);
        map.on_odometry(v_odo, omega_odo, DT);
        if k % 2 != 0 {
            continue; // views at 10 Hz
        }
        let s = (SPEED * t) % LOOP_M;
        let n_views = (LOOP_M / PLACE_M) as u32;
        let mut id = ((s / PLACE_M) as u32).min(n_views - 1);
        rng = rng.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        if SPEED * t > LOOP_M && (rng >> 33) % 1000 < sc.false_recalls_per_mille {
            id = (id + n_views / 4 + ((rng >> 20) % u64::from(n_views / 2)) as u32) % n_views;
        }
        let Some(act) = a.on_view_template(&ViewTemplate { stamp: Stamp::from_secs_f64(t), id, relative_rad: 0.0 })
        else {
            continue;
        };
        if act.kind == ActionKind::CreateNode {
            true_at_exp.push(truth);
        }
        if act.kind == ActionKind::CreateEdge {
            let lap = ((SPEED * t) / LOOP_M) as usize;
            edges_per_lap[lap.min(LAPS - 1)] += 1;
            let p = true_at_exp[act.dest_id as usize];
            if (p.x - truth.x).hypot(p.y - truth.y) > 0.10 {
                wrong_closures += 1;
            }
        }
        let correction = map.on_action(&act, truth);
        if let (Some(c), true) = (correction, correct) {
            a.apply_correction(&c);
        }
        actions.push(act);
    }
    Run {
        actions,
        edges_per_lap,
        experiences: a.experiences().to_vec(),
        truth: true_at_exp,
        wrong_closures,
        min_w_inte,
    }
}

fn grid_coherence(run: &Run, corrected: bool) -> [f64; 2] {
    let k = Params::default().v_scale();
    let phases = |e: &Experience| if corrected { e.corrected } else { e.created };
    [0, 1].map(|axis| {
        let coord = |p: &Pose2| if axis == 0 { p.x } else { p.y };
        coherence(run.experiences.iter().zip(&run.truth).map(|(e, p)| (phases(e).grid[axis], coord(p))), k)
    })
}

fn hd_coherence(run: &Run, corrected: bool) -> f64 {
    let phases = |e: &Experience| if corrected { e.corrected } else { e.created };
    coherence(run.experiences.iter().zip(&run.truth).map(|(e, p)| (phases(e).hd, p.theta)), 1.0)
}

#[test]
fn drifting_loop_closes_on_revisits_and_is_deterministic() {
    let first = run(Params::default(), true);
    let second = run(Params::default(), true);
    assert_eq!(first.actions, second.actions);
    let n_exp = first.experiences.len();
    let edges: usize = first.edges_per_lap.iter().sum();
    println!("experiences {n_exp}, CREATE_EDGE per lap {:?}, wrong {}", first.edges_per_lap, first.wrong_closures);
    assert_eq!(first.edges_per_lap[0], 0, "no view is familiar on the first lap");
    assert!(first.edges_per_lap[1..].iter().all(|&e| e >= 10), "{:?}", first.edges_per_lap);
    assert_eq!(first.wrong_closures, 0);
    // ids are 0, 1, 2, … in order
    assert!(first.experiences.iter().enumerate().all(|(i, e)| e.id as usize == i));
    // laps after the first mostly reuse experiences: far fewer than 5× the first lap's
    let first_lap = first.actions.iter().take_while(|a| a.kind == ActionKind::CreateNode).count();
    println!("first lap {first_lap} experiences; {edges} closures");
    assert!(n_exp < 3 * first_lap, "{n_exp} vs {first_lap}");
}

#[test]
fn corrected_phases_are_globally_coherent() {
    let r = run(Params::default(), true);
    let (g_anchored, g_global) = (grid_coherence(&r, false), grid_coherence(&r, true));
    let (h_anchored, h_global) = (hd_coherence(&r, false), hd_coherence(&r, true));
    println!("grid coherence anchored {g_anchored:?} → global {g_global:?}; HD {h_anchored:.3} → {h_global:.3} rad");
    for axis in 0..2 {
        assert!(g_global[axis] < 0.3, "{g_global:?}");
        assert!(g_global[axis] < 0.5 * g_anchored[axis], "{g_anchored:?} {g_global:?}");
    }
    assert!(h_global < 0.5 * h_anchored && h_global < 0.05, "{h_anchored} {h_global}");
}

#[test]
fn no_closed_loop_never_closes_a_loop() {
    let r = run(Params { closed_loop: false, ..Params::default() }, true);
    assert!(r.actions.iter().all(|a| a.kind == ActionKind::CreateNode));
    assert_eq!(r.edges_per_lap, [0; LAPS]);
    // pure path integration: the phases are exactly the odometric ones, coherent with the odometry,
    // not with the truth; there are about as many experiences per lap as on the first
    println!("no closed loop: {} experiences", r.experiences.len());
    assert!(r.experiences.len() > 4 * r.actions.iter().filter(|a| a.stamp.secs_f64() < LOOP_M / SPEED).count());
}

/// One run's outcome in one line: experiences, edges per lap, wrong closures, grid and HD coherence
/// (created -> corrected).
fn outcome(r: &Run) -> String {
    format!(
        "{} exps, edges {:?}, wrong {}, grid {:.3?} -> {:.3?}, hd {:.3} -> {:.3}",
        r.experiences.len(),
        r.edges_per_lap,
        r.wrong_closures,
        grid_coherence(r, false),
        grid_coherence(r, true),
        hd_coherence(r, false),
        hd_coherence(r, true)
    )
}

#[test]
#[ignore = "a parameter sweep for the report: cargo test -p cogmap-attractor --test scripted_loop -- --ignored --nocapture"]
fn sweep_odometry_error() {
    for err in [(1.02, 0.99, -0.002), (1.03, 0.97, -0.003), (1.05, 0.95, -0.005), (1.08, 0.92, -0.01)] {
        for (recal, gauge) in [(true, 0.0), (true, 0.05), (false, 0.05)] {
            let sc = Scenario { odom_error: err, gauge_m: gauge, ..Scenario::default() };
            let r = run_with(Params { recalibrate_on_correction: recal, ..Params::default() }, true, &sc);
            println!("err {err:?} gauge {gauge} recalibrate {recal}: {}", outcome(&r));
        }
    }
}

#[test]
fn recalibrating_the_network_on_correction_keeps_coherence_when_the_map_moves() {
    // every optimisation also shifts the whole map by up to 5 cm (a moving gauge)
    let sc = Scenario { gauge_m: 0.05, ..Scenario::default() };
    let on = run_with(Params::default(), true, &sc);
    let off = run_with(Params { recalibrate_on_correction: false, ..Params::default() }, true, &sc);
    let (g_on, g_off) = (grid_coherence(&on, true), grid_coherence(&off, true));
    println!(
        "moving map: recalibrate {g_on:?} ({} exps), not {g_off:?} ({} exps)",
        on.experiences.len(),
        off.experiences.len()
    );
    assert!(g_on.iter().all(|&g| g < 0.15), "{g_on:?}");
    assert!(g_off.iter().zip(&g_on).all(|(off, on)| *off > 2.0 * on), "{g_off:?} {g_on:?}");
    assert!(on.experiences.len() < off.experiences.len());
}

#[test]
#[ignore = "a parameter sweep for the report: cargo test -p cogmap-attractor --test scripted_loop -- --ignored --nocapture"]
fn sweep_parameters() {
    let d = Params::default();
    let variants: Vec<(&str, Params)> = vec![
        ("default", d.clone()),
        ("inject_weight 100", Params { inject_weight: 100.0, ..d.clone() }),
        ("inject_weight 1000", Params { inject_weight: 1000.0, ..d.clone() }),
        ("threshold 0.2", Params { familiarity_threshold_rad: 0.2, ..d.clone() }),
        ("threshold 1.0", Params { familiarity_threshold_rad: 1.0, ..d.clone() }),
        ("delta_cali 0.05", Params { delta_cali: 0.05, ..d.clone() }),
        ("delta_cali 0.5", Params { delta_cali: 0.5, ..d.clone() }),
        ("energy 30", Params { energy: 30.0, ..d.clone() }),
        ("energy 300", Params { energy: 300.0, ..d.clone() }),
        ("spacing 1.0", Params { grid_spacing_m: 1.0, ..d.clone() }),
        ("spacing 1.5", Params { grid_spacing_m: 1.5, ..d.clone() }),
    ];
    for ((name, p), false_recalls) in variants.into_iter().flat_map(|v| [(v.clone(), 0), (v, 50)]) {
        let sc = Scenario { odom_error: (1.05, 0.95, -0.005), gauge_m: 0.05, false_recalls_per_mille: false_recalls };
        let r = run_with(p.clone(), true, &sc);
        let k = p.v_scale();
        let g = [0, 1].map(|axis| {
            let c = |q: &Pose2| if axis == 0 { q.x } else { q.y };
            coherence(r.experiences.iter().zip(&r.truth).map(|(e, q)| (e.corrected.grid[axis], c(q))), k)
        });
        println!(
            "{name:20} false {false_recalls:2}‰: {} exps, edges {:?}, wrong {}, global grid {:.3?} rad ({:.1?} mm), hd {:.3}",
            r.experiences.len(),
            r.edges_per_lap,
            r.wrong_closures,
            g,
            g.map(|x| x / k * 1000.0),
            hd_coherence(&r, true)
        );
    }
}
#[test]
#[ignore = "a parameter sweep for the report: cargo test -p cogmap-attractor --test scripted_loop -- --ignored --nocapture"]
fn sweep_injection_threshold_and_decision() {
    for w in [100.0, 200.0, 400.0] {
        for thr in [0.2, 0.5] {
            for (joint, absorb) in [(false, false), (true, false), (false, true), (true, true)] {
                for f in [0u64, 20, 50] {
                    for err in [(1.02, 0.99, -0.002), (1.05, 0.95, -0.005), (1.08, 0.92, -0.01)] {
                        let sc = Scenario { odom_error: err, gauge_m: 0.05, false_recalls_per_mille: f };
                        let p = Params {
                            inject_weight: w,
                            familiarity_threshold_rad: thr,
                            familiarity_joint: joint,
                            familiar_absorbs_calibration: absorb,
                            ..Params::default()
                        };
                        let r = run_with(p, true, &sc);
                        println!(
                            "w {w:3} thr {thr} joint {joint:5} absorb {absorb:5} false {f:2}‰ odo {:.2}: {} exps, \
                             edges {:?}, wrong {}, grid {:.3?}, hd {:.3}, min w_inte {:.3?}",
                            err.0,
                            r.experiences.len(),
                            r.edges_per_lap,
                            r.wrong_closures,
                            grid_coherence(&r, true),
                            hd_coherence(&r, true),
                            r.min_w_inte
                        );
                    }
                }
            }
        }
    }
}

#[test]
fn false_recalls_make_no_false_loop_closure() {
    let sc = Scenario { odom_error: (1.05, 0.95, -0.005), gauge_m: 0.05, false_recalls_per_mille: 50 };
    let r = run_with(Params::default(), true, &sc);
    let (g, h) = (grid_coherence(&r, true), hd_coherence(&r, true));
    println!(
        "5 % false recalls: {} exps, edges {:?}, wrong {}, grid {g:.3?}, hd {h:.3}",
        r.experiences.len(),
        r.edges_per_lap,
        r.wrong_closures
    );
    assert_eq!(r.wrong_closures, 0);
    assert!(r.edges_per_lap[1..].iter().all(|&e| e >= 100), "{:?}", r.edges_per_lap);
    assert!(g.iter().all(|&g| g < 0.5) && h < 0.25, "{g:?} {h}");
    // the paper's Eq. (6) without absorption and the small model's injection weight of 400: false closures
    let literal = Params {
        inject_weight: 400.0,
        familiar_absorbs_calibration: false,
        familiarity_joint: false,
        ..Params::default()
    };
    assert!(run_with(literal, true, &sc).wrong_closures >= 10);
}

#[test]
fn integrator_keeps_its_weight() {
    //! Regression: with Eqs. (2)–(3) as written, two fresh recalls 0.1 s apart push w_cali/w_inte past
    //! √(Δ_cali/Δ_inte) = 10 and the integrator stays pinned at the weight floor for the rest of the run.
    let r = run(Params::default(), true);
    assert!(r.min_w_inte.iter().all(|&w| w > 10.0), "{:?}", r.min_w_inte);
    let literal = run(Params { familiar_absorbs_calibration: false, ..Params::default() }, true);
    assert!(literal.min_w_inte.iter().all(|&w| w <= 1e-3 + 1e-12), "{:?}", literal.min_w_inte);
}

#[test]
#[ignore = "the figures quoted in the Params doc: cargo test -p cogmap-attractor --test scripted_loop -- --ignored --nocapture"]
fn defaults_report() {
    for err in [(1.02, 0.99, -0.002), (1.05, 0.95, -0.005), (1.08, 0.92, -0.01)] {
        for f in [0, 20, 50] {
            let sc = Scenario { odom_error: err, gauge_m: 0.05, false_recalls_per_mille: f };
            let r = run_with(Params::default(), true, &sc);
            println!("defaults, odometry {err:?}, {f:2}‰ false: {}", outcome(&r));
        }
    }
}
