//! The run directory: `map.g2o`, `experiences.csv`, `links.csv`, `actions.csv`, `phases.csv`,
//! `ground_truth.csv`, `summary.json`; written by [`write()`], read back by
//! [`read_dir`]. Stamps are written as `sec.nsec` (exact), numbers in Rust's shortest
//! round-trip form, so reading gives back the same values.
use cogmap_core::{ActionKind, Pose2, Stamp, TopologicalAction};
use cogmap_pipeline::{
    ClosureCheck, Experience, GroundTruthSample, Link, ModulePhases, PhaseRecord, RunRecord, RunResult, Summary,
};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// Why a run directory could not be written or read.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum RecordError {
    /// A file could not be written or read.
    #[error("{}: {source}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// The cause.
        #[source]
        source: std::io::Error,
    },
    /// The output directory holds files of an earlier run (refused without `--force`).
    #[error("{} holds files of an earlier run ({}); use --force to replace them, or another directory", dir.display(), files.join(", "))]
    StaleRun {
        /// The directory.
        dir: PathBuf,
        /// The stale files' names.
        files: Vec<String>,
    },
    /// A file's contents are not what cogmap writes.
    #[error("{}:{line}: {message}", path.display())]
    Parse {
        /// The file.
        path: PathBuf,
        /// 1-based line number.
        line: usize,
        /// What is wrong.
        message: String,
    },
}

const EXPERIENCES: &str = "id,stamp,x,y,theta,created_x,created_y,created_theta";
const LINKS: &str = "from,to,d,heading_rad,facing_rad,delta_time_s,loop_closure,rejected";
/// The header of `links.csv` before the arrival test's `rejected` column (read as all `false`).
const LINKS_WITHOUT_REJECTED: &str = "from,to,d,heading_rad,facing_rad,delta_time_s,loop_closure";
const ACTIONS: &str = "stamp,action,src_id,dest_id,relative_rad";
const PHASES: &str = "id,hd_created,grid_x_created,grid_y_created,hd_corrected,grid_x_corrected,grid_y_corrected";
const GROUND_TRUTH: &str = "stamp,x,y,theta";
const CLOSURE_CHECKS: &str = "stamp,src_id,dest_id,disagreement_m";

/// The header of `phases.csv` with `n` further grid modules (4 columns each after the first module's).
fn phases_header(n: usize) -> String {
    let mut h = PHASES.to_string();
    for k in 1..=n {
        let _ = write!(h, ",grid{k}_x_created,grid{k}_y_created,grid{k}_x_corrected,grid{k}_y_corrected");
    }
    h
}

fn action_name(k: ActionKind) -> &'static str {
    match k {
        ActionKind::CreateNode => "CREATE_NODE",
        ActionKind::CreateEdge => "CREATE_EDGE",
        ActionKind::SetNode => "SET_NODE",
    }
}

/// Writes `bytes` to `path` atomically: into a temporary file beside it (`.NAME.tmp`), flushed to disk,
/// then renamed over `path`. A failure (a full disk, say) removes the temporary file, so `path` is either its
/// old self or complete, never truncated.
///
/// # Errors
/// [`RecordError::Io`] naming `path`.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), RecordError> {
    use std::io::Write as _;
    let name = path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
    let tmp = path.with_file_name(format!(".{name}.tmp"));
    let result = std::fs::File::create(&tmp)
        .and_then(|mut f| f.write_all(bytes).and_then(|()| f.sync_all()))
        .and_then(|()| std::fs::rename(&tmp, path));
    result.map_err(|source| {
        let _ = std::fs::remove_file(&tmp);
        RecordError::Io { path: path.into(), source }
    })
}

fn write_file(dir: &Path, name: &str, text: &str) -> Result<PathBuf, RecordError> {
    let path = dir.join(name);
    write_atomic(&path, text.as_bytes())?;
    Ok(path)
}

/// The files a run directory may hold from an earlier `cogmap run`, `evaluate` or `figures`: what
/// [`prepare`] removes (`fig*.png` and `map_vs_ground_truth.png` besides these).
pub const RUN_FILES: &[&str] = &[
    "map.g2o",
    "experiences.csv",
    "links.csv",
    "actions.csv",
    "phases.csv",
    "ground_truth.csv",
    "closure_checks.csv",
    "summary.json",
    "evaluation.json",
    "est.tum",
    "gt.tum",
    "map_vs_ground_truth.png",
    "grid_modules.png",
    "grid_autocorr.png",
];

fn is_run_file(name: &str) -> bool {
    RUN_FILES.contains(&name)
        || (name.starts_with("fig") && name.ends_with(".png"))
        || (name.starts_with('.') && name.ends_with(".tmp"))
}

/// Makes `dir` ready for a new run: created if missing; if it holds files of an earlier run (see
/// [`RUN_FILES`]), they are removed when `force`, else the run is refused, so that stale figures or an old
/// evaluation never sit beside new CSVs. Other files are left alone.
///
/// # Errors
/// [`RecordError::StaleRun`] listing the stale files (without `force`); [`RecordError::Io`].
pub fn prepare(dir: &Path, force: bool) -> Result<(), RecordError> {
    let io = |path: &Path| {
        let path = path.to_path_buf();
        move |source| RecordError::Io { path, source }
    };
    std::fs::create_dir_all(dir).map_err(io(dir))?;
    let mut stale = Vec::new();
    for entry in std::fs::read_dir(dir).map_err(io(dir))? {
        let entry = entry.map_err(io(dir))?;
        let name = entry.file_name().to_string_lossy().into_owned();
        if is_run_file(&name) && entry.file_type().map_err(io(dir))?.is_file() {
            stale.push(name);
        }
    }
    stale.sort();
    if stale.is_empty() {
        return Ok(());
    }
    if !force {
        return Err(RecordError::StaleRun { dir: dir.into(), files: stale });
    }
    for name in stale {
        let path = dir.join(name);
        std::fs::remove_file(&path).map_err(io(&path))?;
    }
    Ok(())
}

/// The CSV files of the record, `(file name, contents)`.
pub fn to_csv(record: &RunRecord) -> Vec<(&'static str, String)> {
    let mut e = format!("{EXPERIENCES}\n");
    for x in &record.experiences {
        let (p, c) = (x.pose, x.created);
        let _ = writeln!(e, "{},{},{},{},{},{},{},{}", x.id, x.stamp, p.x, p.y, p.theta, c.x, c.y, c.theta);
    }
    let mut l = format!("{LINKS}\n");
    for x in &record.links {
        let _ = writeln!(
            l,
            "{},{},{},{},{},{},{},{}",
            x.from, x.to, x.d, x.heading_rad, x.facing_rad, x.delta_time_s, x.loop_closure, x.rejected
        );
    }
    let mut a = format!("{ACTIONS}\n");
    for x in &record.actions {
        let _ = writeln!(a, "{},{},{},{},{}", x.stamp, action_name(x.kind), x.src_id, x.dest_id, x.relative_rad);
    }
    let n_modules = record.phases.iter().map(|x| x.modules.len()).max().unwrap_or(0);
    let mut ph = phases_header(n_modules);
    ph.push('\n');
    for x in &record.phases {
        let _ = write!(
            ph,
            "{},{},{},{},{},{},{}",
            x.id,
            x.hd_created,
            x.grid_created[0],
            x.grid_created[1],
            x.hd_corrected,
            x.grid_corrected[0],
            x.grid_corrected[1]
        );
        for m in &x.modules {
            let _ = write!(ph, ",{},{},{},{}", m.created[0], m.created[1], m.corrected[0], m.corrected[1]);
        }
        ph.push('\n');
    }
    let mut g = format!("{GROUND_TRUTH}\n");
    for x in &record.ground_truth {
        let _ = writeln!(g, "{},{},{},{}", x.stamp, x.pose.x, x.pose.y, x.pose.theta);
    }
    let mut files =
        vec![("experiences.csv", e), ("links.csv", l), ("actions.csv", a), ("phases.csv", ph), ("ground_truth.csv", g)];
    if !record.closure_checks.is_empty() {
        let mut c = format!("{CLOSURE_CHECKS}\n");
        for x in &record.closure_checks {
            let d: Vec<String> = x.disagreement_m.iter().map(f64::to_string).collect();
            let _ = writeln!(c, "{},{},{},{}", x.stamp, x.src_id, x.dest_id, d.join(";"));
        }
        files.push(("closure_checks.csv", c));
    }
    files
}

/// Reads a run directory written by [`write()`]: the record, and its `summary.json` (the parameters the run
/// used among it). `phases.csv` and `ground_truth.csv` may be missing (empty), `summary.json` too (then
/// it is `None` and so is [`RunRecord::neural`](cogmap_pipeline::RunRecord::neural)).
///
/// # Errors
/// [`RecordError::Io`] for a missing `experiences.csv`, `links.csv` or `actions.csv`;
/// [`RecordError::Parse`] naming file and line, also for a NaN or infinite number, a duplicate experience
/// or phase id, and a link to an experience that `experiences.csv` does not have.
pub fn read_dir(dir: &Path) -> Result<(RunRecord, Option<Summary>), RecordError> {
    let experiences = read_csv(&dir.join("experiences.csv"), EXPERIENCES, true, |f| {
        Ok(Experience {
            id: f.u32(0)?,
            stamp: f.stamp(1)?,
            pose: Pose2::new(f.f64(2)?, f.f64(3)?, f.f64(4)?),
            created: Pose2::new(f.f64(5)?, f.f64(6)?, f.f64(7)?),
        })
    })?;
    let links_path = dir.join("links.csv");
    let links_text =
        std::fs::read_to_string(&links_path).map_err(|source| RecordError::Io { path: links_path.clone(), source })?;
    let old_links = links_text.lines().next().is_some_and(|h| h.trim() == LINKS_WITHOUT_REJECTED);
    let links_header = if old_links { LINKS_WITHOUT_REJECTED } else { LINKS };
    let links = parse_csv(&links_path, &links_text, links_header, |f| {
        Ok(Link {
            from: f.u32(0)?,
            to: f.u32(1)?,
            d: f.f64(2)?,
            heading_rad: f.f64(3)?,
            facing_rad: f.f64(4)?,
            delta_time_s: f.f64(5)?,
            loop_closure: f.get(6)?.parse().map_err(|_| "loop_closure is not true/false".to_string())?,
            // links.csv has no information matrix (map.g2o has it).
            information: [[0.0; 3]; 3],
            rejected: !old_links && f.get(7)?.parse().map_err(|_| "rejected is not true/false".to_string())?,
        })
    })?;
    let actions = read_actions(dir)?;
    let phases = read_phases(dir)?;
    let ground_truth = read_csv(&dir.join("ground_truth.csv"), GROUND_TRUTH, false, ground_truth_row)?;
    let summary = read_summary(dir)?;
    let (neural, grid_modules) =
        summary.as_ref().map_or((None, Vec::new()), |s| (Some(s.neural), s.grid_modules.clone()));
    let closure_checks = read_closure_checks(dir)?;
    check_rows(dir, &experiences, &links, &phases)?;
    let record = RunRecord {
        experiences: values(experiences),
        links: values(links),
        phases: values(phases),
        actions: values(actions),
        ground_truth: values(ground_truth),
        neural,
        grid_modules,
        closure_checks: values(closure_checks),
    };
    Ok((record, summary))
}

/// `actions.csv` (required).
fn read_actions(dir: &Path) -> Result<Vec<(usize, TopologicalAction)>, RecordError> {
    read_csv(&dir.join("actions.csv"), ACTIONS, true, |f| {
        let kind = match f.get(1)? {
            "CREATE_NODE" => ActionKind::CreateNode,
            "CREATE_EDGE" => ActionKind::CreateEdge,
            "SET_NODE" => ActionKind::SetNode,
            other => return Err(format!("unknown action {other:?}")),
        };
        Ok(TopologicalAction {
            stamp: f.stamp(0)?,
            kind,
            src_id: f.u32(2)?,
            dest_id: f.u32(3)?,
            relative_rad: f.f64(4)?,
        })
    })
}

/// `phases.csv` (may be missing): its header says how many further grid modules it has.
fn read_phases(dir: &Path) -> Result<Vec<(usize, PhaseRecord)>, RecordError> {
    let phases_path = dir.join("phases.csv");
    let n_modules = match std::fs::read_to_string(&phases_path) {
        Ok(text) => {
            let first = text.lines().next().unwrap_or_default().trim();
            let n = first.split(',').count().saturating_sub(7) / 4;
            if first != phases_header(n) {
                return Err(RecordError::Parse {
                    path: phases_path,
                    line: 1,
                    message: format!("expected the header {PHASES:?} (and 4 columns per further module)"),
                });
            }
            n
        }
        Err(_) => 0,
    };
    let header = phases_header(n_modules);
    read_csv(&phases_path, &header, false, |f| {
        let modules = (0..n_modules)
            .map(|k| {
                let c = 7 + 4 * k;
                Ok(ModulePhases { created: [f.f64(c)?, f.f64(c + 1)?], corrected: [f.f64(c + 2)?, f.f64(c + 3)?] })
            })
            .collect::<Result<Vec<_>, String>>()?;
        Ok(PhaseRecord {
            id: f.u32(0)?,
            hd_created: f.f64(1)?,
            grid_created: [f.f64(2)?, f.f64(3)?],
            hd_corrected: f.f64(4)?,
            grid_corrected: [f.f64(5)?, f.f64(6)?],
            modules,
        })
    })
}

/// `summary.json` (may be missing).
fn read_summary(dir: &Path) -> Result<Option<Summary>, RecordError> {
    let summary_path = dir.join("summary.json");
    Ok(match std::fs::read_to_string(&summary_path) {
        Ok(text) => {
            let s: Summary = serde_json::from_str(&text).map_err(|e| RecordError::Parse {
                path: summary_path.clone(),
                line: e.line(),
                message: e.to_string(),
            })?;
            Some(s)
        }
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => None,
        Err(source) => return Err(RecordError::Io { path: summary_path, source }),
    })
}

/// `closure_checks.csv` (may be missing).
fn read_closure_checks(dir: &Path) -> Result<Vec<(usize, ClosureCheck)>, RecordError> {
    read_csv(&dir.join("closure_checks.csv"), CLOSURE_CHECKS, false, |f| {
        let disagreement_m = f
            .get(3)?
            .split(';')
            .filter(|s| !s.is_empty())
            .map(|s| s.parse().map_err(|_| format!("column 4: {s:?} is not a number")))
            .collect::<Result<Vec<f64>, String>>()?;
        Ok(ClosureCheck { stamp: f.stamp(0)?, src_id: f.u32(1)?, dest_id: f.u32(2)?, disagreement_m })
    })
}

/// Writes the run directory (created if missing) and returns the files written.
///
/// # Errors
/// [`RecordError::Io`] naming the file.
///
/// Every file is written atomically ([`write_atomic`]) and `summary.json` last; if any write fails, the
/// files this call wrote are removed again, so a full disk leaves no half run behind that looks whole.
/// Call [`prepare`] first for a fresh directory.
pub fn write(run: &RunResult, dir: &Path) -> Result<Vec<PathBuf>, RecordError> {
    std::fs::create_dir_all(dir).map_err(|source| RecordError::Io { path: dir.into(), source })?;
    let summary = serde_json::to_string_pretty(&run.summary).unwrap_or_default();
    let mut files = vec![("map.g2o", run.g2o.clone())];
    files.extend(to_csv(&run.record));
    files.push(("summary.json", summary));
    let mut written = Vec::new();
    for (name, text) in files {
        match write_file(dir, name, &text) {
            Ok(path) => written.push(path),
            Err(e) => {
                for path in &written {
                    let _ = std::fs::remove_file(path);
                }
                return Err(e);
            }
        }
    }
    Ok(written)
}

/// One CSV row's fields.
struct Fields<'a>(Vec<&'a str>);

impl<'a> Fields<'a> {
    fn get(&self, i: usize) -> Result<&'a str, String> {
        self.0.get(i).copied().ok_or_else(|| format!("missing column {}", i + 1))
    }
    fn f64(&self, i: usize) -> Result<f64, String> {
        let s = self.get(i)?;
        let v: f64 = s.parse().map_err(|_| format!("column {}: {s:?} is not a number", i + 1))?;
        if !v.is_finite() {
            return Err(format!("column {}: {s:?} is not a finite number", i + 1));
        }
        Ok(v)
    }
    fn u32(&self, i: usize) -> Result<u32, String> {
        let s = self.get(i)?;
        s.parse().map_err(|_| format!("column {}: {s:?} is not an id", i + 1))
    }
    fn stamp(&self, i: usize) -> Result<Stamp, String> {
        let s = self.get(i)?;
        parse_stamp(s).ok_or_else(|| format!("column {}: {s:?} is not a stamp sec.nsec", i + 1))
    }
}

/// Parses a stamp written as `sec.nsec` (nine digits) or as plain seconds.
pub fn parse_stamp(s: &str) -> Option<Stamp> {
    match s.split_once('.') {
        Some((sec, nsec)) if nsec.len() == 9 => Some(Stamp::from_sec_nsec(sec.parse().ok()?, nsec.parse().ok()?)),
        _ => s.parse::<f64>().ok().filter(|v| v.is_finite()).map(Stamp::from_secs_f64),
    }
}

fn read_csv<T>(
    path: &Path,
    header: &str,
    required: bool,
    row: impl Fn(&Fields<'_>) -> Result<T, String>,
) -> Result<Vec<(usize, T)>, RecordError> {
    let text = match std::fs::read_to_string(path) {
        Ok(t) => t,
        Err(e) if !required && e.kind() == std::io::ErrorKind::NotFound => return Ok(Vec::new()),
        Err(source) => return Err(RecordError::Io { path: path.into(), source }),
    };
    parse_csv(path, &text, header, row)
}

/// The rows of `text` (read from `path`, which errors name) under the header `header`, with their line numbers.
fn parse_csv<T>(
    path: &Path,
    text: &str,
    header: &str,
    row: impl Fn(&Fields<'_>) -> Result<T, String>,
) -> Result<Vec<(usize, T)>, RecordError> {
    let err = |line, message| RecordError::Parse { path: path.into(), line, message };
    let mut lines = text.lines().enumerate();
    match lines.next() {
        Some((_, h)) if h.trim() == header => {}
        _ => return Err(err(1, format!("expected the header {header:?}"))),
    }
    lines
        .filter(|(_, l)| !l.trim().is_empty())
        .map(|(i, l)| {
            row(&Fields(l.split(',').map(str::trim).collect())).map(|v| (i + 1, v)).map_err(|m| err(i + 1, m))
        })
        .collect()
}

/// The checks [`read_dir`] makes across rows: experience ids unique, every link joining two experiences of
/// `experiences.csv`, phase ids unique. Errors name the file and line.
fn check_rows(
    dir: &Path,
    experiences: &[(usize, Experience)],
    links: &[(usize, Link)],
    phases: &[(usize, PhaseRecord)],
) -> Result<(), RecordError> {
    let err = |file: &str, line, message| RecordError::Parse { path: dir.join(file), line, message };
    let mut ids = std::collections::HashMap::new();
    for (line, e) in experiences {
        if let Some(first) = ids.insert(e.id, *line) {
            return Err(err("experiences.csv", *line, format!("experience {} already defined on line {first}", e.id)));
        }
    }
    for (line, l) in links {
        for end in [l.from, l.to] {
            if !ids.contains_key(&end) {
                return Err(err(
                    "links.csv",
                    *line,
                    format!("link {} -> {} names experience {end}, which experiences.csv does not have", l.from, l.to),
                ));
            }
        }
    }
    let mut phase_ids = std::collections::HashMap::new();
    for (line, p) in phases {
        if let Some(first) = phase_ids.insert(p.id, *line) {
            return Err(err(
                "phases.csv",
                *line,
                format!("phases of experience {} already given on line {first}", p.id),
            ));
        }
    }
    Ok(())
}

/// The header of the simulator's exact ground truth beside a bag (`<bag>.gt.csv`).
const EXACT_GROUND_TRUTH: &str = "time,x,y,yaw";

fn ground_truth_row(f: &Fields<'_>) -> Result<GroundTruthSample, String> {
    Ok(GroundTruthSample { stamp: f.stamp(0)?, pose: Pose2::new(f.f64(1)?, f.f64(2)?, f.f64(3)?) })
}

/// Ground truth from a file: the simulator's exact one (`<bag>.gt.csv`, header `time,x,y,yaw`) or a run
/// directory's `ground_truth.csv` (`stamp,x,y,theta`), chosen by the file's header.
///
/// # Errors
/// [`RecordError::Io`] if it cannot be read, [`RecordError::Parse`] (naming the line) for another header or a
/// bad row.
pub fn read_ground_truth(path: &Path) -> Result<Vec<GroundTruthSample>, RecordError> {
    let text = std::fs::read_to_string(path).map_err(|source| RecordError::Io { path: path.into(), source })?;
    let header = match text.lines().next().map(str::trim) {
        Some(EXACT_GROUND_TRUTH) => EXACT_GROUND_TRUTH,
        Some(GROUND_TRUTH) => GROUND_TRUTH,
        _ => {
            let message = format!(
                "expected the header \"{EXACT_GROUND_TRUTH}\" (a simulated bag's .gt.csv) or \"{GROUND_TRUTH}\""
            );
            return Err(RecordError::Parse { path: path.into(), line: 1, message });
        }
    };
    Ok(values(parse_csv(path, &text, header, ground_truth_row)?))
}

fn values<T>(rows: Vec<(usize, T)>) -> Vec<T> {
    rows.into_iter().map(|(_, v)| v).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `prepare` clears (or refuses) exactly the files a run makes: every file `write` and the figures
    /// write must count as a run file, or a stale one would survive next to a new run.
    #[test]
    fn ground_truth_reads_both_headers_and_names_a_bad_one() {
        let dir = tempfile::tempdir().expect("tempdir");
        let (exact, run, bad) = (dir.path().join("b.gt.csv"), dir.path().join("g.csv"), dir.path().join("x.csv"));
        std::fs::write(&exact, "time,x,y,yaw\n1.500000000,0.25,-1,3.0\n2,0,0,0\n").expect("write");
        std::fs::write(&run, "stamp,x,y,theta\n1.5,0.25,-1,3.0\n").expect("write");
        std::fs::write(&bad, "t,x,y\n1,2,3\n").expect("write");
        let a = read_ground_truth(&exact).expect("exact");
        assert_eq!(a.len(), 2);
        assert_eq!(a[0].stamp, Stamp(1_500_000_000));
        assert_eq!(a[0].pose, Pose2::new(0.25, -1.0, 3.0));
        assert_eq!(read_ground_truth(&run).expect("run")[0], a[0]);
        let e = read_ground_truth(&bad).expect_err("bad header").to_string();
        assert!(e.contains("x.csv") && e.contains("time,x,y,yaw") && e.contains("stamp,x,y,theta"), "{e}");
        std::fs::write(&bad, "time,x,y,yaw\n1,2,oops,0\n").expect("write");
        let e = read_ground_truth(&bad).expect_err("bad row").to_string();
        assert!(e.contains(":2"), "{e}");
    }

    #[test]
    fn every_file_a_run_makes_is_a_run_file() {
        let check = ClosureCheck { stamp: Stamp::default(), src_id: 1, dest_id: 0, disagreement_m: vec![0.01] };
        let record = RunRecord { closure_checks: vec![check], ..RunRecord::default() };
        let names: Vec<&str> = to_csv(&record).into_iter().map(|(name, _)| name).collect();
        assert!(names.contains(&"closure_checks.csv"), "{names:?}");
        let figures = ["fig2_local_vs_global.png", "fig6_evolution.png", "grid_modules.png", "grid_autocorr.png"];
        for name in names.into_iter().chain(["map.g2o", "summary.json", ".links.csv.tmp"]).chain(figures) {
            assert!(is_run_file(name), "{name} is not cleared by prepare");
        }
        assert!(!is_run_file("notes.txt") && !is_run_file("config.yaml"));
    }
}
