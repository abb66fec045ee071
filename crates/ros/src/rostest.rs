//! What every Rust rostest node shares: the JUnit report, the set-up of a node that checks a bag run
//! against the offline pipeline ([`BagTest`]), the receive loops ([`Inbox`], [`receive_until`],
//! [`receive_until_replay_ends`]) and the evaluation of a map received from the nodes ([`ros_record`],
//! [`check_ate`]).
//!
//! rostest decides pass or fail **only** from the XML file a test node writes to the path it passes
//! as `--gtest_output=xml:PATH`; the node's exit code is ignored, and a node that writes nothing
//! counts as an error. [`TestReport`] collects named cases and writes that file:
//!
//! ```
//! use cogmap_ros::rostest::TestReport;
//! let dir = tempfile::tempdir().unwrap();
//! let path = dir.path().join("out.xml");
//! let args = vec!["node".to_string(), format!("--gtest_output=xml:{}", path.display())];
//! let mut report = TestReport::from_args("smoke", args);
//! report.check("answer", 6 * 7 == 42, || "arithmetic is broken".into());
//! report.check("fails", 1 > 2, || "1 is not greater than 2".into());
//! report.write().unwrap();
//! let xml = std::fs::read_to_string(&path).unwrap();
//! assert!(xml.contains(r#"tests="2" failures="1""#));
//! assert!(xml.contains(r#"<failure message="1 is not greater than 2""#));
//! ```
use std::fmt::Write as _;
use std::path::PathBuf;
use std::time::{Duration, Instant};

/// One test case: its name, how long it took, and the failure message if it failed.
#[derive(Debug, Clone, PartialEq)]
pub struct Case {
    /// Case name (the JUnit `testcase` name).
    pub name: String,
    /// Wall time since the previous case (or the report's start).
    pub time: Duration,
    /// `None` when the case passed.
    pub failure: Option<String>,
}

/// A JUnit test suite that a rostest node fills in and writes at the end.
#[derive(Debug)]
pub struct TestReport {
    suite: String,
    output: Option<PathBuf>,
    cases: Vec<Case>,
    started: Instant,
    last: Instant,
}

/// The path in a `--gtest_output=xml:PATH` argument. A path ending in `/` is a directory, as in
/// gtest: the file is then `<dir>/<suite>.xml`.
pub fn gtest_output_path<I: IntoIterator<Item = String>>(args: I, suite: &str) -> Option<PathBuf> {
    args.into_iter().find_map(|a| {
        let p = a.strip_prefix("--gtest_output=xml:").or_else(|| a.strip_prefix("--gtest_output=xml"))?;
        if p.is_empty() {
            return Some(PathBuf::from(format!("{suite}.xml")));
        }
        if p.ends_with('/') {
            return Some(PathBuf::from(p).join(format!("{suite}.xml")));
        }
        Some(PathBuf::from(p))
    })
}

impl TestReport {
    /// A report for suite `suite` that will be written where `args` (usually
    /// `std::env::args()`) say with `--gtest_output=xml:PATH`; with no such argument
    /// [`TestReport::write`] only prints the summary.
    pub fn from_args<I: IntoIterator<Item = String>>(suite: &str, args: I) -> Self {
        let now = Instant::now();
        TestReport {
            suite: suite.to_string(),
            output: gtest_output_path(args, suite),
            cases: Vec::new(),
            started: now,
            last: now,
        }
    }

    /// A report from the process's own arguments.
    pub fn from_env(suite: &str) -> Self {
        Self::from_args(suite, std::env::args())
    }

    /// Records case `name` with `result` (`Err(message)` = failure) and logs it.
    pub fn case(&mut self, name: &str, result: Result<(), String>) {
        let now = Instant::now();
        match &result {
            Ok(()) => eprintln!("[{}] {name}: ok", self.suite),
            Err(m) => eprintln!("[{}] {name}: FAILED: {m}", self.suite),
        }
        self.cases.push(Case { name: name.to_string(), time: now - self.last, failure: result.err() });
        self.last = now;
    }

    /// Records case `name`: passed if `ok`, else failed with the message `why()`.
    pub fn check(&mut self, name: &str, ok: bool, why: impl FnOnce() -> String) {
        self.case(name, if ok { Ok(()) } else { Err(why()) });
    }

    /// The cases recorded so far.
    pub fn cases(&self) -> &[Case] {
        &self.cases
    }

    /// Number of failed cases.
    pub fn failures(&self) -> usize {
        self.cases.iter().filter(|c| c.failure.is_some()).count()
    }

    /// The JUnit XML of the report. A report with no case gets one failed case, `no_cases`,
    /// so an empty run can never pass.
    pub fn to_xml(&self) -> String {
        let mut cases = self.cases.clone();
        if cases.is_empty() {
            cases.push(Case {
                name: "no_cases".into(),
                time: Duration::ZERO,
                failure: Some("the test node recorded no test case".into()),
            });
        }
        let failures = cases.iter().filter(|c| c.failure.is_some()).count();
        let suite = xml_escape(&self.suite);
        let mut s = String::from("<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n");
        let _ = writeln!(
            s,
            r#"<testsuite name="{suite}" tests="{}" failures="{failures}" errors="0" time="{:.3}">"#,
            cases.len(),
            self.started.elapsed().as_secs_f64()
        );
        for c in &cases {
            let name = xml_escape(&c.name);
            let t = c.time.as_secs_f64();
            match &c.failure {
                None => {
                    let _ = writeln!(s, r#"  <testcase classname="{suite}" name="{name}" time="{t:.3}"/>"#);
                }
                Some(m) => {
                    let m = xml_escape(m);
                    let _ = writeln!(s, r#"  <testcase classname="{suite}" name="{name}" time="{t:.3}">"#);
                    let _ = writeln!(s, r#"    <failure message="{m}" type="AssertionError">{m}</failure>"#);
                    let _ = writeln!(s, "  </testcase>");
                }
            }
        }
        s.push_str("</testsuite>\n");
        s
    }

    /// Writes the XML to the `--gtest_output` path (creating its folder) and prints a summary.
    ///
    /// # Errors
    /// The I/O error, with the path, if the file cannot be written.
    pub fn write(&self) -> std::io::Result<()> {
        let total = self.cases.len();
        eprintln!("[{}] {} of {total} cases passed", self.suite, total - self.failures());
        let Some(path) = &self.output else {
            eprintln!("[{}] no --gtest_output=xml:PATH given; not writing JUnit XML", self.suite);
            return Ok(());
        };
        let with_path = |e: std::io::Error| std::io::Error::new(e.kind(), format!("{}: {e}", path.display()));
        if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
            std::fs::create_dir_all(dir).map_err(with_path)?;
        }
        std::fs::write(path, self.to_xml()).map_err(with_path)
    }
}

fn xml_escape(s: &str) -> String {
    let mut out = String::with_capacity(s.len());
    for ch in s.chars() {
        match ch {
            '&' => out.push_str("&amp;"),
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '"' => out.push_str("&quot;"),
            '\'' => out.push_str("&apos;"),
            c if c.is_control() && c != '\n' && c != '\t' => out.push(' '),
            c => out.push(c),
        }
    }
    out
}

/// The `main` of every Rust rostest node: runs `run` with the suite's [`TestReport`] (from
/// `--gtest_output=xml:PATH`), records an error it returns as the failed case `setup`, writes the JUnit file
/// and exits non-zero only when the file cannot be written (rostest reads the cases from the file).
pub fn main(suite: &str, run: impl FnOnce(&mut TestReport) -> anyhow::Result<()>) {
    let mut report = TestReport::from_env(suite);
    if let Err(e) = run(&mut report) {
        report.case("setup", Err(format!("{e:#}")));
    }
    if let Err(e) = report.write() {
        eprintln!("test_{suite}: cannot write the JUnit XML: {e}");
        std::process::exit(1);
    }
}

/// The reference of a rostest node: the offline pipeline on `bag` with `slam`, reading the bag's camera
/// and odometry under `topics`' root and the ground truth from
/// [`OVERHEAD_POSE`](crate::topics::OVERHEAD_POSE) — what the ROS nodes get from the replayer.
///
/// # Errors
/// [`cogmap_offline::run_bag`]'s, naming the bag.
pub fn offline_run(
    bag: &std::path::Path,
    slam: cogmap_pipeline::SlamParams,
    topics: &crate::topics::Topics,
) -> anyhow::Result<cogmap_offline::BagRun> {
    let options = cogmap_offline::RunOptions {
        topics: cogmap_offline::BagTopics {
            camera: format!("/{}", topics.camera_compressed()),
            odom: format!("/{}", topics.odom()),
            ground_truth: crate::topics::OVERHEAD_POSE.into(),
        },
        ..cogmap_offline::RunOptions::default()
    };
    Ok(cogmap_offline::run_bag(bag, slam, &options, |_| {})?)
}

/// What a test node keeps of the messages it receives (on one channel, from [`crate::node::forward`]).
pub trait Inbox {
    /// The node's input enum.
    type Msg;
    /// Keeps what it needs of `m`.
    fn take(&mut self, m: Self::Msg);
}

/// Takes every message that has arrived on `rx` into `seen`; returns how many.
pub fn drain<S: Inbox>(rx: &std::sync::mpsc::Receiver<S::Msg>, seen: &mut S) -> usize {
    let mut n = 0;
    while let Ok(m) = rx.try_recv() {
        seen.take(m);
        n += 1;
    }
    n
}

/// Receives into `seen` until `until(seen)` holds (`Some(true)`), `timeout` passes (`Some(false)`) or
/// the node shuts down (`None`).
pub fn receive_until<S: Inbox>(
    rx: &std::sync::mpsc::Receiver<S::Msg>,
    seen: &mut S,
    timeout: Duration,
    mut until: impl FnMut(&S) -> bool,
) -> Option<bool> {
    crate::node::wait_until(timeout, || {
        drain(rx, seen);
        until(seen)
    })
}

/// How a bag run ended for a test node ([`receive_until_replay_ends`]).
#[derive(Debug, Clone, Copy)]
pub struct ReplayEnd {
    /// `Some(true)`: the replayer left and the pipeline went quiet; `Some(false)`: not within the
    /// timeout; `None`: the test node was shut down.
    pub done: Option<bool>,
    /// Whether the replayer's `/clock` publisher was ever seen.
    pub replayer_seen: bool,
    /// Wall time of the run.
    pub wall: Duration,
    /// The timeout.
    pub timeout: Duration,
}

impl ReplayEnd {
    /// Records case `name`: the replayer finished and the pipeline went quiet within the timeout.
    pub fn check(&self, report: &mut TestReport, name: &str) {
        report.check(name, self.done == Some(true), || {
            format!(
                "the replayer did not finish and go quiet within {:?} (replayer seen: {})",
                self.timeout, self.replayer_seen
            )
        });
    }
}

/// Receives into `seen` until the replayer has left (`clock`, a subscription to `/clock`, has had a
/// publisher and has none any more) and nothing has arrived for `quiet`; at most `timeout`. `tick` runs
/// at every poll (every 10 ms), after the messages are taken.
pub fn receive_until_replay_ends<S: Inbox>(
    rx: &std::sync::mpsc::Receiver<S::Msg>,
    seen: &mut S,
    clock: &crate::node::Input,
    (timeout, quiet): (Duration, Duration),
    mut tick: impl FnMut(),
) -> ReplayEnd {
    let started = Instant::now();
    let (mut last_input, mut replayer_seen) = (Instant::now(), false);
    let done = crate::node::wait_until(timeout, || {
        if drain(rx, seen) > 0 {
            last_input = Instant::now();
        }
        tick();
        replayer_seen |= clock.publisher_count() > 0;
        replayer_seen && clock.publisher_count() == 0 && last_input.elapsed() >= quiet
    });
    ReplayEnd { done, replayer_seen, wall: started.elapsed(), timeout }
}

/// The set-up of a test node that runs the nodes on a bag and compares them with the offline pipeline.
#[derive(Debug, Clone)]
pub struct BagTest {
    /// The nodes' topics (`~topic_root`).
    pub topics: crate::topics::Topics,
    /// `~bag` (required).
    pub bag: PathBuf,
    /// The pipeline's parameters (`~view`, `~attractor`, `~expmap`, `~odometry`).
    pub slam: cogmap_pipeline::SlamParams,
}

/// The offline reference running on its own thread ([`BagTest::offline`]).
#[derive(Debug)]
pub struct Offline(std::thread::JoinHandle<anyhow::Result<(cogmap_offline::BagRun, Duration)>>);

impl Offline {
    /// The reference run and its wall time.
    ///
    /// # Errors
    /// The run's error, or that it panicked.
    pub fn join(self) -> anyhow::Result<(cogmap_offline::BagRun, Duration)> {
        self.0.join().map_err(|_| anyhow::anyhow!("the offline run panicked"))?
    }
}

impl BagTest {
    /// Connects to the master as node `name` and reads the topics, `~bag` and the pipeline's parameters.
    ///
    /// # Errors
    /// A parameter that is missing (`~bag`) or cannot be read, naming it.
    pub fn start(name: &str) -> anyhow::Result<Self> {
        crate::node::init(name);
        let topics = crate::topics::from_param()?;
        let bag: String = crate::params::get_or("~bag", String::new())?;
        anyhow::ensure!(!bag.is_empty(), "parameter ~bag is not set");
        Ok(BagTest { topics, bag: PathBuf::from(bag), slam: crate::params::slam_params()? })
    }

    /// The offline pipeline on the bag ([`offline_run`]), started now on its own thread, in parallel
    /// with the ROS run.
    pub fn offline(&self) -> Offline {
        let (bag, slam, topics) = (self.bag.clone(), self.slam.clone(), self.topics.clone());
        Offline(std::thread::spawn(move || {
            let t = Instant::now();
            offline_run(&bag, slam, &topics).map(|r| (r, t.elapsed()))
        }))
    }
}

/// The map the nodes published, with the actions received and the reference's ground truth, as a
/// [`cogmap_pipeline::RunRecord`] for evaluation: the same builder as `cogmap evaluate --bag`.
///
/// # Errors
/// When the builder has no map.
pub fn ros_record<'a>(
    map: &cogmap_msgs::cogmap::TopologicalMap,
    actions: impl IntoIterator<Item = &'a cogmap_core::TopologicalAction>,
    ground_truth: &[cogmap_pipeline::GroundTruthSample],
) -> anyhow::Result<(cogmap_pipeline::RunRecord, cogmap_offline::recorded::RecordedReport)> {
    let mut rec = cogmap_offline::recorded::RecordedRun::default();
    rec.push_map_msg(map);
    actions.into_iter().for_each(|a| rec.push_action(*a));
    ground_truth.iter().for_each(|g| rec.push_ground_truth(*g));
    rec.finish().ok_or_else(|| anyhow::anyhow!("no map"))
}

/// Records case `ate_under_threshold`: the SE(2)-aligned ATE of the nodes' map `ros` under `max_ate`
/// metres; logs it beside the offline run's.
pub fn check_ate(
    report: &mut TestReport,
    ros: Option<&cogmap_pipeline::RunRecord>,
    offline: &cogmap_pipeline::RunRecord,
    max_ate: f64,
) {
    let options = cogmap_eval::EvalOptions::default();
    let ate = ros.and_then(|r| cogmap_eval::evaluate(r, &options).ate);
    if let (Some(a), Some(o)) = (&ate, &cogmap_eval::evaluate(offline, &options).ate) {
        eprintln!(
            "[{}] ATE (ROS map) SE(2) rmse {:.4} m, Sim(2) rmse {:.4} m (scale {:.3}) over {} experiences; \
             offline SE(2) rmse {:.4} m; threshold {max_ate} m",
            report.suite, a.se2.stats.rmse, a.sim2.stats.rmse, a.sim2.transform.scale, a.se2.stats.n, o.se2.stats.rmse
        );
    }
    report.check("ate_under_threshold", ate.as_ref().is_some_and(|a| a.se2.stats.rmse < max_ate), || match &ate {
        Some(a) => format!("SE(2)-aligned ATE rmse {:.4} m >= {max_ate} m", a.se2.stats.rmse),
        None => "no ATE: no map or no ground truth".into(),
    });
}

/// A drive round a 1 m square, the fixture of the experience-map tests: odometry at 20 Hz from `start_s`,
/// per side 5 s at 0.2 m/s, then a 1 s turn of 90° plus `drift` rad (so that the loop does not close by
/// itself); CREATE_NODE at the start and at the first three corners, CREATE_EDGE 3 → 0 at the fourth;
/// then 0.5 s standing still.
pub fn square_drive(start_s: f64, drift: f64) -> (Vec<cogmap_core::Odometry>, Vec<cogmap_core::TopologicalAction>) {
    use cogmap_core::{ActionKind, Odometry, Stamp, TopologicalAction};
    let (mut odometry, mut actions, mut t) = (Vec::new(), Vec::new(), start_s);
    let sample = |t: f64, v: f64, w: f64| Odometry::new(Stamp::from_secs_f64(t), v, w);
    let act = |t: f64, kind, src_id, dest_id| TopologicalAction {
        stamp: Stamp::from_secs_f64(t),
        kind,
        src_id,
        dest_id,
        relative_rad: 0.0,
    };
    odometry.push(sample(t, 0.0, 0.0));
    actions.push(act(t, ActionKind::CreateNode, 0, 0));
    for k in 1..=4u32 {
        for _ in 0..100 {
            t += 0.05;
            odometry.push(sample(t, 0.2, 0.0));
        }
        for _ in 0..20 {
            t += 0.05;
            odometry.push(sample(t, 0.0, std::f64::consts::FRAC_PI_2 + drift));
        }
        let kind = if k == 4 { ActionKind::CreateEdge } else { ActionKind::CreateNode };
        actions.push(act(t, kind, k - 1, k % 4));
    }
    for _ in 0..10 {
        t += 0.05;
        odometry.push(sample(t, 0.0, 0.0));
    }
    (odometry, actions)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn args(a: &[&str]) -> Vec<String> {
        a.iter().map(|s| s.to_string()).collect()
    }

    #[test]
    fn finds_the_gtest_output_path() {
        let p = gtest_output_path(args(&["x", "__name:=t", "--gtest_output=xml:/tmp/r/a.xml"]), "s");
        assert_eq!(p, Some(PathBuf::from("/tmp/r/a.xml")));
        assert_eq!(gtest_output_path(args(&["--gtest_output=xml:/d/"]), "s"), Some(PathBuf::from("/d/s.xml")));
        assert_eq!(gtest_output_path(args(&["x", "--text"]), "s"), None);
    }

    #[test]
    fn escapes_and_counts() {
        let mut r = TestReport::from_args("a<b", args(&[]));
        r.check("one", true, || unreachable!());
        r.case("two", Err("got \"3\" & wanted <4>".into()));
        let x = r.to_xml();
        assert!(x.contains(r#"name="a&lt;b" tests="2" failures="1""#), "{x}");
        assert!(x.contains("got &quot;3&quot; &amp; wanted &lt;4&gt;"), "{x}");
        assert_eq!(r.failures(), 1);
    }

    #[test]
    fn an_empty_report_fails() {
        let r = TestReport::from_args("empty", args(&[]));
        assert!(r.to_xml().contains(r#"tests="1" failures="1""#));
    }

    #[test]
    fn writes_into_a_new_folder() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("sub/x.xml");
        let r = TestReport::from_args("w", vec![format!("--gtest_output=xml:{}", path.display())]);
        r.write().unwrap();
        assert!(std::fs::read_to_string(path).unwrap().contains("no_cases"));
    }
}
