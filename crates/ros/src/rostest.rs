//! The one JUnit helper every Rust rostest node uses.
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
