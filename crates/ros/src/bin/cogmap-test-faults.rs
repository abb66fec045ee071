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
use cogmap_pipeline::RunRecord;
use cogmap_ros::{
    node, params,
    rostest::{self, BagTest, Inbox, TestReport},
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

/// `~` parameters of the test (beyond [`BagTest`]'s).
struct Limits {
    min_ratio: f64,
    max_link: f64,
    max_ate: f64,
    max_end_gap: f64,
    timeout: Duration,
    quiet: Duration,
    expect_up: String,
    map_file: String,
}

impl Limits {
    fn read() -> anyhow::Result<Self> {
        Ok(Limits {
            min_ratio: params::get_or("~min_experience_ratio", 0.95)?,
            max_link: params::get_or("~max_link_gt_m", 0.2)?,
            max_ate: params::get_or("~max_ate_m", 0.5)?,
            max_end_gap: params::get_or("~max_end_gap_s", 5.0)?,
            timeout: Duration::from_secs_f64(params::get_or("~timeout", 600.0)?),
            quiet: Duration::from_secs_f64(params::get_or("~quiet", 12.0)?),
            expect_up: params::get_or("~expect_up", String::new())?,
            map_file: params::get_or("~map_file", String::new())?,
        })
    }
}

/// What the test keeps of the nodes' output.
#[derive(Default)]
struct Seen {
    /// Actions by stamp: a replay after a restart sends some again.
    actions: BTreeMap<Stamp, TopologicalAction>,
    sent: usize,
    map: Option<cogmap::TopologicalMap>,
    lockstep: Vec<String>,
    errors: Vec<String>,
}

impl Inbox for Seen {
    type Msg = In;
    fn take(&mut self, m: In) {
        match m {
            In::Action(a) => {
                self.sent += 1;
                if let Ok(a) = convert::action(&a) {
                    self.actions.entry(a.stamp).or_insert(a);
                }
            }
            In::Map(m) => self.map = Some(m),
            In::Log(l) => {
                if l.msg.contains("out of lockstep") {
                    self.lockstep.push(format!("{}: {}", l.name, l.msg));
                }
                if l.level >= Log::ERROR && l.name != "/test_faults" {
                    self.errors.push(format!("{}: {}", l.name, l.msg));
                }
            }
        }
    }
}

/// The kills, done at their bag times: one group at a time, the next only when its nodes are back.
struct Killer {
    kills: Vec<Kill>,
    first_clock: Option<Stamp>,
    now_clock: Option<Stamp>,
    last_poll: Instant,
}

impl Killer {
    /// Notes the bag time `/clock` reached, and every 100 ms kills or checks who is back.
    fn tick(&mut self, clock: &mpsc::Receiver<Stamp>) {
        while let Ok(t) = clock.try_recv() {
            self.first_clock = self.first_clock.or(Some(t));
            self.now_clock = self.now_clock.max(Some(t));
        }
        if self.last_poll.elapsed() < Duration::from_millis(100) {
            return;
        }
        self.last_poll = Instant::now();
        let bag_s = match (self.first_clock, self.now_clock) {
            (Some(a), Some(b)) => b.seconds_since(a),
            _ => 0.0,
        };
        // The kill in progress: wait until its nodes are back.
        if let Some(k) = self.kills.iter_mut().find(|k| k.when.is_some() && k.back.is_none()) {
            let back = k.nodes.iter().zip(&k.killed).all(|(n, &old)| pid_of(n).is_some_and(|p| p != old));
            if back {
                k.back = k.when.map(|w| w.elapsed());
                let after = k.back.unwrap_or_default().as_secs_f64();
                eprintln!("test_faults: {:?} back after {after:.2} s", k.nodes);
            }
        } else if let Some(k) = self.kills.iter_mut().find(|k| k.when.is_none() && bag_s >= k.at_s) {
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
}

fn run(report: &mut TestReport) -> anyhow::Result<()> {
    let test = BagTest::start("test_faults")?;
    let topics = &test.topics;
    let kills = parse_kills(&params::get_or::<String>("~kills", String::new())?)?;
    let limits = Limits::read()?;
    let (tx, rx) = mpsc::channel();
    let _inputs = [
        node::forward(&topics.action(), &tx, In::Action)?,
        node::forward(&topics.map(), &tx, In::Map)?,
        node::forward("/rosout", &tx, In::Log)?,
    ];
    let (clock_tx, clock_rx) = mpsc::channel::<Stamp>();
    let clock = node::forward(topics::CLOCK, &clock_tx, |c: Clock| convert::stamp_from_ros(c.clock))?;
    drop(tx);
    let offline = test.offline();

    let mut seen = Seen::default();
    let mut killer = Killer { kills, first_clock: None, now_clock: None, last_poll: Instant::now() };
    let end = rostest::receive_until_replay_ends(&rx, &mut seen, &clock, (limits.timeout, limits.quiet), || {
        killer.tick(&clock_rx)
    });
    if end.done.is_none() {
        return Ok(());
    }
    end.check(report, "pipeline_goes_quiet");
    for k in &killer.kills {
        let name = format!("killed_and_back_{}", k.nodes.join("+").replace('/', ""));
        report.check(&name, k.killed.iter().all(|&p| p > 0) && k.back.is_some(), || format!("{k:?}"));
    }
    if !limits.expect_up.is_empty() {
        let up = pid_of(&limits.expect_up);
        report.check("empty_private_parameter_starts", up.is_some(), || {
            format!("{}, started with `_map_file:=`, is not registered with the master", limits.expect_up)
        });
    }
    let (off, _) = offline.join()?;
    let reference = &off.result.record;
    eprintln!("test_faults: {} actions received ({} distinct stamps)", seen.sent, seen.actions.len());
    check_run(report, &seen, reference, &limits);
    let Some(map) = &seen.map else {
        report.case("map_received", Err("no ExperienceMap/Map".into()));
        return Ok(());
    };
    check_map(report, map, reference, &limits);
    let created = creation_stamps(&seen, &test.slam, &limits.map_file);
    check_links(report, map, &created, reference, limits.max_link);
    let record = rostest::ros_record(map, seen.actions.values(), &reference.ground_truth).ok().map(|(r, _)| r);
    rostest::check_ate(report, record.as_ref(), reference, limits.max_ate);
    Ok(())
}

/// The pipeline finished (its last action near the offline run's), with no lockstep warning or error.
fn check_run(report: &mut TestReport, seen: &Seen, reference: &RunRecord, limits: &Limits) {
    let max_end_gap = limits.max_end_gap;
    let last_ros = seen.actions.keys().next_back().copied();
    let last_off = reference.actions.last().map(|a| a.stamp);
    report.check(
        "pipeline_finishes",
        matches!((last_ros, last_off), (Some(r), Some(o)) if o.seconds_since(r) <= max_end_gap),
        || format!("last action ROS {last_ros:?}, offline {last_off:?} (more than {max_end_gap} s apart)"),
    );
    let lockstep = &seen.lockstep;
    report.check("no_out_of_lockstep", lockstep.is_empty(), || {
        format!("{} warnings, first: {:?}", lockstep.len(), lockstep.first())
    });
    let errors = &seen.errors;
    report.check("no_node_errors", errors.is_empty(), || format!("{} errors: {:?}", errors.len(), errors));
}

/// The final map kept (almost) every experience of the offline run.
fn check_map(report: &mut TestReport, map: &cogmap::TopologicalMap, reference: &RunRecord, limits: &Limits) {
    let n_off = reference.experiences.len();
    let n_ros = map.node.len();
    let ratio = n_ros as f64 / n_off.max(1) as f64;
    eprintln!(
        "test_faults: {n_ros} experiences ({:.1} % of the offline run's {n_off}), {} links",
        100.0 * ratio,
        map.edge.len()
    );
    report.check("experiences_kept", ratio >= limits.min_ratio, || {
        format!(
            "{n_ros} experiences, {:.1} % of the offline run's {n_off} (want >= {:.0} %)",
            100.0 * ratio,
            100.0 * limits.min_ratio
        )
    });
}

/// Creation stamp of each experience: as the map saved it in `~map_file` (saved within `~save_period`
/// of its last change, long before the run goes quiet), else the first CREATE_NODE naming it that this
/// node received (an action published while this node was reconnecting to a restarted attractor is
/// not received here, although the map got it in the replay).
fn creation_stamps(seen: &Seen, slam: &cogmap_pipeline::SlamParams, map_file: &str) -> BTreeMap<u32, Stamp> {
    let mut created: BTreeMap<u32, Stamp> = BTreeMap::new();
    if !map_file.is_empty() {
        let path = std::path::Path::new(map_file);
        match cogmap_expmap::ExperienceMap::load(path, slam.expmap.clone(), slam.odometry.clone()) {
            Ok(m) => created.extend(m.experiences().iter().map(|e| (e.id, e.stamp))),
            Err(e) => eprintln!("test_faults: creation stamps from the actions only: {e}"),
        }
    }
    for a in seen.actions.values().filter(|a| a.kind == ActionKind::CreateNode) {
        created.entry(a.dest_id).or_insert(a.stamp);
    }
    created
}

/// No link joins experiences more than `max_link` apart in ground truth (at their creation stamps).
fn check_links(
    report: &mut TestReport,
    map: &cogmap::TopologicalMap,
    created: &BTreeMap<u32, Stamp>,
    reference: &RunRecord,
    max_link: f64,
) {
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
}
