//! rostest node of `tests/faults*.test`: the four nodes on a bag (launched with `respawn` and a
//! `map_file`), pipeline nodes killed with SIGKILL mid-run and restarted by roslaunch with the same
//! name and parameters, checked against the offline pipeline on the same bag.
//!
//! `~kills` lists the kills as `node@seconds`, seconds of bag time after the first `/clock`; nodes
//! joined by `+` are killed together (`experience_map+attractor+local_view@60`: the whole pipeline
//! restarts from its files, a `map_file:=` reload). A node's pid comes from its XML-RPC `getPid`;
//! the next kill waits until the killed nodes are back (a new pid).
//!
//! The run is over when the replayer has left and nothing has arrived for `~quiet` s. Cases: every
//! kill done and every node back; the pipeline finishes (the last action within `~max_end_gap_s`
//! of the offline run's last); no "out of lockstep" on `/rosout`; the final `ExperienceMap/Map`
//! has at least `~min_experience_ratio` of the offline run's experiences; no link joins
//! experiences more than `~max_link_gt_m` apart in ground truth (at their creation stamps); ATE
//! under `~max_ate_m` (creation stamps from the map's own `~map_file`); and with `~expect_up`, that node (started with an empty private
//! parameter, `_map_file:=`) is running.
use anyhow::Context;
use cogmap_core::{ActionKind, Stamp, TopologicalAction};
use cogmap_eval::{EvalOptions, GroundTruth};
use cogmap_msgs::{cogmap, convert, rosgraph_msgs::Clock, rosgraph_msgs::Log};
use cogmap_offline::recorded::RecordedRun;
use cogmap_ros::{
    node, params,
    rostest::{self, TestReport},
    topics,
};
use std::collections::BTreeMap;
use std::sync::mpsc;
use std::time::{Duration, Instant};
use xml_rpc::Value as X;

enum In {
    Action(cogmap::TopologicalAction),
    Map(cogmap::TopologicalMap),
    Log(Log),
}

/// One group of nodes killed together at `at_s` seconds of bag time.
#[derive(Debug)]
struct Kill {
    nodes: Vec<String>,
    at_s: f64,
    /// Pid of each node when killed.
    killed: Vec<i64>,
    /// Wall time of the kill, and when every node was back.
    when: Option<Instant>,
    back: Option<Duration>,
}

fn parse_kills(s: &str) -> anyhow::Result<Vec<Kill>> {
    s.split(',')
        .filter(|k| !k.trim().is_empty())
        .map(|k| {
            let (nodes, at) = k.trim().split_once('@').with_context(|| format!("~kills: {k:?} is not node@seconds"))?;
            let at_s: f64 = at.parse().with_context(|| format!("~kills: {at:?} in {k:?} is not seconds"))?;
            let nodes = nodes.split('+').map(|n| format!("/{}", n.trim().trim_start_matches('/'))).collect();
            Ok(Kill { nodes, at_s, killed: Vec::new(), when: None, back: None })
        })
        .collect()
}

/// Calls `method(args)` over XML-RPC at `uri`; the value of a ROS `[code, message, value]` answer.
fn call(uri: &str, method: &str, args: Vec<X>) -> anyhow::Result<X> {
    let url: xml_rpc::Url = uri.parse().with_context(|| format!("bad URI {uri}"))?;
    let answer = xml_rpc::call_value(&url, method, args)
        .map_err(|e| anyhow::anyhow!("{method} at {uri}: {e}"))?
        .map_err(|f| anyhow::anyhow!("{method} at {uri}: fault {}", f.message))?;
    let mut v = &answer[..];
    while let [X::Array(inner)] = v {
        v = inner;
    }
    match v {
        [X::Int(1), _, value] => Ok(value.clone()),
        other => anyhow::bail!("{method} at {uri}: {other:?}"),
    }
}

/// The pid of node `name` (`None` while it is not registered or does not answer).
fn pid_of(name: &str) -> Option<i64> {
    let master = std::env::var("ROS_MASTER_URI").unwrap_or_else(|_| "http://localhost:11311".into());
    let me = X::String("/test_faults".into());
    let X::String(uri) = call(&master, "lookupNode", vec![me.clone(), X::String(name.into())]).ok()? else {
        return None;
    };
    match call(&uri, "getPid", vec![me]).ok()? {
        X::Int(p) => Some(i64::from(p)),
        _ => None,
    }
}

fn main() {
    rostest::main("faults", run);
}

fn run(report: &mut TestReport) -> anyhow::Result<()> {
    node::init("test_faults");
    let topics = cogmap_ros::topics::from_param()?;
    let bag: String = params::get_or("~bag", String::new())?;
    anyhow::ensure!(!bag.is_empty(), "parameter ~bag is not set");
    let slam = params::slam_params()?;
    let mut kills = parse_kills(&params::get_or::<String>("~kills", String::new())?)?;
    let min_ratio: f64 = params::get_or("~min_experience_ratio", 0.95)?;
    let max_link: f64 = params::get_or("~max_link_gt_m", 0.2)?;
    let max_ate: f64 = params::get_or("~max_ate_m", 0.5)?;
    let max_end_gap: f64 = params::get_or("~max_end_gap_s", 5.0)?;
    let timeout = Duration::from_secs_f64(params::get_or("~timeout", 600.0)?);
    let quiet = Duration::from_secs_f64(params::get_or("~quiet", 12.0)?);
    let expect_up: String = params::get_or("~expect_up", String::new())?;
    let map_file: String = params::get_or("~map_file", String::new())?;

    let (tx, rx) = mpsc::channel();
    let _inputs = [
        node::forward(&topics.action(), &tx, In::Action)?,
        node::forward(&topics.map(), &tx, In::Map)?,
        node::forward("/rosout", &tx, In::Log)?,
    ];
    let (clock_tx, clock_rx) = mpsc::channel::<Stamp>();
    let clock = node::forward(topics::CLOCK, &clock_tx, |c: Clock| convert::stamp_from_ros(c.clock))?;
    drop(tx);

    let offline = {
        let (bag, slam, topics) = (bag.clone(), slam.clone(), topics.clone());
        std::thread::spawn(move || rostest::offline_run(std::path::Path::new(&bag), slam, &topics))
    };

    // Actions by stamp: a replay after a restart sends some again.
    let mut actions: BTreeMap<Stamp, TopologicalAction> = BTreeMap::new();
    let (mut sent, mut map, mut lockstep, mut errors) =
        (0usize, None::<cogmap::TopologicalMap>, Vec::new(), Vec::new());
    let (mut first_clock, mut now_clock) = (None::<Stamp>, None::<Stamp>);
    let mut last_input = Instant::now();
    let mut replayer_seen = false;
    let mut last_poll = Instant::now();
    let done = node::wait_until(timeout, || {
        while let Ok(m) = rx.try_recv() {
            match m {
                In::Action(a) => {
                    sent += 1;
                    if let Ok(a) = convert::action(&a) {
                        actions.entry(a.stamp).or_insert(a);
                    }
                }
                In::Map(m) => map = Some(m),
                In::Log(l) => {
                    if l.msg.contains("out of lockstep") {
                        lockstep.push(format!("{}: {}", l.name, l.msg));
                    }
                    if l.level >= Log::ERROR && l.name != "/test_faults" {
                        errors.push(format!("{}: {}", l.name, l.msg));
                    }
                }
            }
            last_input = Instant::now();
        }
        while let Ok(t) = clock_rx.try_recv() {
            first_clock = first_clock.or(Some(t));
            now_clock = now_clock.max(Some(t));
        }
        replayer_seen |= clock.publisher_count() > 0;
        if last_poll.elapsed() >= Duration::from_millis(100) {
            last_poll = Instant::now();
            let bag_s = match (first_clock, now_clock) {
                (Some(a), Some(b)) => b.seconds_since(a),
                _ => 0.0,
            };
            // The kill in progress: wait until its nodes are back.
            if let Some(k) = kills.iter_mut().find(|k| k.when.is_some() && k.back.is_none()) {
                let back = k.nodes.iter().zip(&k.killed).all(|(n, &old)| pid_of(n).is_some_and(|p| p != old));
                if back {
                    k.back = k.when.map(|w| w.elapsed());
                    eprintln!(
                        "test_faults: {:?} back after {:.2} s",
                        k.nodes,
                        k.back.unwrap_or_default().as_secs_f64()
                    );
                }
            } else if let Some(k) = kills.iter_mut().find(|k| k.when.is_none() && bag_s >= k.at_s) {
                for n in &k.nodes {
                    let pid = pid_of(n).unwrap_or(-1);
                    if pid > 0 {
                        let status = std::process::Command::new("kill").args(["-9", &pid.to_string()]).status();
                        eprintln!("test_faults: kill -9 {n} (pid {pid}) at {bag_s:.1} s of bag time: {status:?}");
                    }
                    k.killed.push(pid);
                }
                k.when = Some(Instant::now());
            }
        }
        replayer_seen && clock.publisher_count() == 0 && last_input.elapsed() >= quiet
    });
    if done.is_none() {
        return Ok(());
    }
    report.check("pipeline_goes_quiet", done == Some(true), || {
        format!("the replayer did not finish and go quiet within {timeout:?} (replayer seen: {replayer_seen})")
    });
    for k in &kills {
        let name = format!("killed_and_back_{}", k.nodes.join("+").replace('/', ""));
        report.check(&name, k.killed.iter().all(|&p| p > 0) && k.back.is_some(), || format!("{k:?}"));
    }
    if !expect_up.is_empty() {
        let up = pid_of(&expect_up);
        report.check("empty_private_parameter_starts", up.is_some(), || {
            format!("{expect_up}, started with `_map_file:=`, is not registered with the master")
        });
    }
    let off = offline.join().map_err(|_| anyhow::anyhow!("the offline run panicked"))??;
    let reference = &off.result.record;

    eprintln!("test_faults: {} actions received ({} distinct stamps)", sent, actions.len());
    let last_ros = actions.keys().next_back().copied();
    let last_off = reference.actions.last().map(|a| a.stamp);
    report.check(
        "pipeline_finishes",
        matches!((last_ros, last_off), (Some(r), Some(o)) if o.seconds_since(r) <= max_end_gap),
        || format!("last action ROS {last_ros:?}, offline {last_off:?} (more than {max_end_gap} s apart)"),
    );
    report.check("no_out_of_lockstep", lockstep.is_empty(), || {
        format!("{} warnings, first: {:?}", lockstep.len(), lockstep.first())
    });
    report.check("no_node_errors", errors.is_empty(), || format!("{} errors: {:?}", errors.len(), errors));

    let Some(map) = map else {
        report.case("map_received", Err("no ExperienceMap/Map".into()));
        return Ok(());
    };
    let n_off = reference.experiences.len();
    let n_ros = map.node.len();
    let ratio = n_ros as f64 / n_off.max(1) as f64;
    eprintln!(
        "test_faults: {n_ros} experiences ({:.1} % of the offline run's {n_off}), {} links",
        100.0 * ratio,
        map.edge.len()
    );
    report.check("experiences_kept", ratio >= min_ratio, || {
        format!(
            "{n_ros} experiences, {:.1} % of the offline run's {n_off} (want >= {:.0} %)",
            100.0 * ratio,
            100.0 * min_ratio
        )
    });

    // Creation stamp of each experience: as the map saved it in `~map_file` (saved within `~save_period`
    // of its last change, long before the run goes quiet), else the first CREATE_NODE naming it that this
    // node received (an action published while this node was reconnecting to a restarted attractor is
    // not received here, although the map got it in the replay).
    let mut created: BTreeMap<u32, Stamp> = BTreeMap::new();
    if !map_file.is_empty() {
        match cogmap_expmap::ExperienceMap::load(
            std::path::Path::new(&map_file),
            slam.expmap.clone(),
            slam.odometry.clone(),
        ) {
            Ok(m) => created.extend(m.experiences().iter().map(|e| (e.id, e.stamp))),
            Err(e) => eprintln!("test_faults: creation stamps from the actions only: {e}"),
        }
    }
    for a in actions.values().filter(|a| a.kind == ActionKind::CreateNode) {
        created.entry(a.dest_id).or_insert(a.stamp);
    }
    let gt = GroundTruth::new(&reference.ground_truth, EvalOptions::default().max_ground_truth_gap_s);
    let at = |id: u32| created.get(&id).and_then(|&t| gt.at(t));
    let (mut worst, mut bad, mut unknown) = (0.0f64, Vec::new(), 0usize);
    for e in &map.edge {
        match (at(e.source_id), at(e.destination_id)) {
            (Some(a), Some(b)) => {
                let d = (a.x - b.x).hypot(a.y - b.y);
                worst = worst.max(d);
                if d > max_link {
                    bad.push(format!("{} -> {}: {d:.2} m", e.source_id, e.destination_id));
                }
            }
            _ => unknown += 1,
        }
    }
    eprintln!("test_faults: longest link in ground truth {worst:.3} m ({unknown} links without ground truth)");
    report.check("links_close_in_ground_truth", bad.is_empty() && unknown == 0, || {
        format!(
            "{} links longer than {max_link} m, {unknown} without a creation stamp or ground truth: {:?}",
            bad.len(),
            &bad[..bad.len().min(10)]
        )
    });

    let mut rec = RecordedRun::default();
    rec.push_map_msg(&map);
    actions.values().for_each(|a| rec.push_action(*a));
    reference.ground_truth.iter().for_each(|g| rec.push_ground_truth(*g));
    let record = rec.finish().map(|(r, _)| r);
    let ate = record.and_then(|r| cogmap_eval::evaluate(&r, &EvalOptions::default()).ate);
    let off_ate = cogmap_eval::evaluate(reference, &EvalOptions::default()).ate;
    if let (Some(a), Some(o)) = (&ate, &off_ate) {
        eprintln!(
            "test_faults: ATE SE(2) rmse {:.4} m (offline, uninterrupted: {:.4} m); threshold {max_ate} m",
            a.se2.stats.rmse, o.se2.stats.rmse
        );
    }
    report.check("ate_under_threshold", ate.is_some_and(|a| a.se2.stats.rmse < max_ate), || match ate {
        Some(a) => format!("SE(2)-aligned ATE rmse {:.4} m >= {max_ate} m", a.se2.stats.rmse),
        None => "no ATE".into(),
    });
    Ok(())
}
