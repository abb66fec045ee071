//! rostest node of `tests/e2e*.test`: the four nodes on a bag against the offline pipeline on the
//! same bag, in-process, with the same parameters (`~view`, `~attractor`, `~expmap` from
//! `config/irat.yaml`).
//!
//! It records every `LocalView/Template`, `Attractor/TopologicalAction`, `ExperienceMap/Correction`
//! and the latest `ExperienceMap/Map` and `Attractor/Phases`; the run is over when the replayer has
//! left (its `/clock` publisher is gone) and nothing has arrived for `~quiet` s (default 8). Then
//! each assertion is one JUnit case: counts, map, phases and actions equal to the offline run, and
//! the map's ATE against `/overhead/pose` under `~max_ate_m`.
//! Parameters: `~bag` (required), `~max_ate_m` (default 0.35), `~min_templates` (default 20),
//! `~timeout` (s for the whole run, default 500), `~quiet` (default 8: longer than the experience map's
//! `~idle_flush` of 5 s plus a publish period, so that the map compared is the one after the map's own
//! end-of-input flush, where it solves for its deferred loop closures as the offline run does at its end).
use cogmap_core::{ActionKind, TopologicalAction};
use cogmap_msgs::{cogmap, convert, rosgraph_msgs::Clock};
use cogmap_pipeline::RunRecord;
use cogmap_ros::{
    node, params,
    rostest::{self, BagTest, Inbox, TestReport},
    topics,
};
use std::sync::mpsc;
use std::time::Duration;

/// Positions, phases and angles must agree to this (radians or metres).
const TOLERANCE: f64 = 1e-9;

enum In {
    Template,
    Action(cogmap::TopologicalAction),
    Map(cogmap::TopologicalMap),
    Correction,
    Phases(cogmap::ExperiencePhases),
}

#[derive(Default)]
struct Seen {
    templates: usize,
    actions: Vec<TopologicalAction>,
    bad_actions: Vec<String>,
    map: Option<cogmap::TopologicalMap>,
    maps: usize,
    corrections: usize,
    phases: Option<cogmap::ExperiencePhases>,
}

impl Inbox for Seen {
    type Msg = In;
    fn take(&mut self, m: In) {
        match m {
            In::Template => self.templates += 1,
            In::Action(a) => match convert::action(&a) {
                Ok(a) => self.actions.push(a),
                Err(e) => self.bad_actions.push(e.to_string()),
            },
            In::Map(m) => {
                self.maps += 1;
                self.map = Some(m);
            }
            In::Correction => self.corrections += 1,
            In::Phases(p) => self.phases = Some(p),
        }
    }
}

fn main() {
    rostest::main("e2e", run);
}

fn run(report: &mut TestReport) -> anyhow::Result<()> {
    let test = BagTest::start("test_e2e")?;
    let topics = &test.topics;
    let max_ate: f64 = params::get_or("~max_ate_m", 0.35)?;
    let min_templates: u64 = params::get_or("~min_templates", 20)?;
    let timeout = Duration::from_secs_f64(params::get_or("~timeout", 500.0)?);
    let quiet = Duration::from_secs_f64(params::get_or("~quiet", 8.0)?);

    let (tx, rx) = mpsc::channel();
    let _inputs = [
        node::forward(&topics.template(), &tx, |_: cogmap::ViewTemplate| In::Template)?,
        node::forward(&topics.action(), &tx, In::Action)?,
        node::forward(&topics.map(), &tx, In::Map)?,
        node::forward(&topics.correction(), &tx, |_: cogmap::MapCorrection| In::Correction)?,
        node::forward(&topics.phases(), &tx, In::Phases)?,
    ];
    let (clock_tx, clock_rx) = mpsc::channel::<()>();
    let clock = node::forward(topics::CLOCK, &clock_tx, |_: Clock| ())?;
    drop(tx);
    let offline = test.offline(); // the reference, in parallel with the ROS run

    let mut seen = Seen::default();
    let end = rostest::receive_until_replay_ends(&rx, &mut seen, &clock, (timeout, quiet), || {
        while clock_rx.try_recv().is_ok() {}
    });
    if end.done.is_none() {
        return Ok(()); // shut down: write what we have
    }
    end.check(report, "pipeline_finishes");
    eprintln!(
        "test_e2e: ROS run {:.1} s wall: {} templates, {} actions, {} maps, {} corrections",
        end.wall.as_secs_f64(),
        seen.templates,
        seen.actions.len(),
        seen.maps,
        seen.corrections
    );
    let (off, off_wall) = offline.join()?;
    if let Some(e) = &off.read_error {
        anyhow::bail!("the offline reference stopped at damage in {}: {e}", test.bag.display());
    }
    eprintln!(
        "test_e2e: offline run {:.1} s wall ({} messages skipped{})",
        off_wall.as_secs_f64(),
        off.skipped,
        off.first_skipped.as_deref().map(|s| format!(", first: {s}")).unwrap_or_default()
    );
    check_counts(report, &seen, &off.result.summary.counts, min_templates);
    let reference = &off.result.record;
    report.check("actions_equal_offline", same_actions(&seen.actions, &reference.actions).is_ok(), || {
        same_actions(&seen.actions, &reference.actions).err().unwrap_or_default()
    });
    let ros_record = seen.map.as_ref().map(|m| {
        let r = rostest::ros_record(m, &seen.actions, &reference.ground_truth);
        r.map(|(record, what)| {
            eprintln!("test_e2e: ROS map: {what}");
            record
        })
    });
    let map_diff = match &ros_record {
        None => Err("no ExperienceMap/Map received".to_string()),
        Some(Err(e)) => Err(format!("{e:#}")),
        Some(Ok(r)) => same_map(r, reference),
    };
    report.case("map_equals_offline", map_diff);
    let phase_diff = match &seen.phases {
        None => Err("no Attractor/Phases received".to_string()),
        Some(p) => same_phases(p, reference),
    };
    report.case("phases_equal_offline", phase_diff);
    rostest::check_ate(report, ros_record.as_ref().and_then(|r| r.as_ref().ok()), reference, max_ate);
    Ok(())
}

/// The cases on what the nodes published: decodable actions, a template per image, experiences,
/// loop closures and corrections.
fn check_counts(report: &mut TestReport, seen: &Seen, counts: &cogmap_pipeline::RunCounts, min_templates: u64) {
    report.check("actions_decode", seen.bad_actions.is_empty(), || format!("{:?}", seen.bad_actions));
    report.check("templates_created", counts.templates >= min_templates && seen.templates > 0, || {
        format!(
            "offline made {} templates (want >= {min_templates}); ROS published {}",
            counts.templates, seen.templates
        )
    });
    report.check("one_template_per_image", seen.templates as u64 == counts.images, || {
        format!("ROS published {} templates for {} images of the bag", seen.templates, counts.images)
    });
    let creates = seen.actions.iter().filter(|a| a.kind == ActionKind::CreateNode).count();
    let edges = seen.actions.iter().filter(|a| a.kind == ActionKind::CreateEdge).count();
    report.check("experiences_created", creates > 1, || format!("{creates} CREATE_NODE actions"));
    report.check("loop_closures", edges > 0, || "no CREATE_EDGE action".into());
    report.check("corrections_received", seen.corrections > 0, || "no MapCorrection".into());
}

fn close(a: f64, b: f64) -> bool {
    (a - b).abs() <= TOLERANCE
}

/// `Err` names the first difference between the two action streams.
fn same_actions(ros: &[TopologicalAction], offline: &[TopologicalAction]) -> Result<(), String> {
    for (k, (a, b)) in ros.iter().zip(offline).enumerate() {
        let same = a.stamp == b.stamp
            && a.kind == b.kind
            && a.src_id == b.src_id
            && a.dest_id == b.dest_id
            && close(a.relative_rad, b.relative_rad);
        if !same {
            return Err(format!("action {k}: ROS {a:?}, offline {b:?}"));
        }
    }
    if ros.len() != offline.len() {
        return Err(format!("ROS published {} actions, offline made {}", ros.len(), offline.len()));
    }
    Ok(())
}

/// `Err` names the first difference between the ROS map and the offline map.
fn same_map(ros: &RunRecord, offline: &RunRecord) -> Result<(), String> {
    if ros.experiences.len() != offline.experiences.len() || ros.links.len() != offline.links.len() {
        return Err(format!(
            "ROS map {} experiences / {} links, offline {} / {}",
            ros.experiences.len(),
            ros.links.len(),
            offline.experiences.len(),
            offline.links.len()
        ));
    }
    let mut worst = 0.0f64;
    for (a, b) in ros.experiences.iter().zip(&offline.experiences) {
        let d = (a.pose.x - b.pose.x).abs().max((a.pose.y - b.pose.y).abs());
        let dth = cogmap_core::angle::wrap_pi(a.pose.theta - b.pose.theta).abs();
        worst = worst.max(d);
        if a.id != b.id || d > TOLERANCE || dth > TOLERANCE {
            return Err(format!("experience {}: ROS {:?}, offline {:?}", a.id, a.pose, b));
        }
    }
    for (k, (a, b)) in ros.links.iter().zip(&offline.links).enumerate() {
        let same = a.from == b.from
            && a.to == b.to
            && (a.d - b.d).abs() <= 1e-9
            && (a.delta_time_s - b.delta_time_s).abs() <= 1e-6
            // The loop closures rebuilt from the published map (cogmap_offline::recorded) are the map's own.
            && a.loop_closure == b.loop_closure;
        if !same {
            return Err(format!("link {k}: ROS {a:?}, offline {b:?}"));
        }
    }
    eprintln!("test_e2e: map equal: largest position difference {worst:.3e} m");
    Ok(())
}

/// `Err` names the first difference between the ROS phases and the offline phases.
fn same_phases(ros: &cogmap::ExperiencePhases, offline: &RunRecord) -> Result<(), String> {
    if ros.id.len() != offline.phases.len() {
        return Err(format!("ROS phases of {} experiences, offline {}", ros.id.len(), offline.phases.len()));
    }
    let circ = |a: f64, b: f64| cogmap_core::angle::wrap_pi(a - b).abs() <= TOLERANCE;
    for (i, p) in offline.phases.iter().enumerate() {
        let get = |v: &[f64]| v.get(i).copied().unwrap_or(f64::NAN);
        let same = ros.id[i] == p.id
            && circ(get(&ros.hd_created), p.hd_created)
            && circ(get(&ros.grid_x_created), p.grid_created[0])
            && circ(get(&ros.grid_y_created), p.grid_created[1])
            && circ(get(&ros.hd_corrected), p.hd_corrected)
            && circ(get(&ros.grid_x_corrected), p.grid_corrected[0])
            && circ(get(&ros.grid_y_corrected), p.grid_corrected[1]);
        if !same {
            return Err(format!(
                "experience {}: ROS hd {}/{} grid ({}, {})/({}, {}), offline {p:?}",
                ros.id[i],
                get(&ros.hd_created),
                get(&ros.hd_corrected),
                get(&ros.grid_x_created),
                get(&ros.grid_y_created),
                get(&ros.grid_x_corrected),
                get(&ros.grid_y_corrected)
            ));
        }
    }
    Ok(())
}
