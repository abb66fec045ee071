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
const LINKS: &str = "from,to,d,heading_rad,facing_rad,delta_time_s,loop_closure";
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

fn write_file(dir: &Path, name: &str, text: &str) -> Result<PathBuf, RecordError> {
    let path = dir.join(name);
    std::fs::write(&path, text).map_err(|source| RecordError::Io { path: path.clone(), source })?;
    Ok(path)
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
            "{},{},{},{},{},{},{}",
            x.from, x.to, x.d, x.heading_rad, x.facing_rad, x.delta_time_s, x.loop_closure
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

/// Reads a run directory written by [`write()`]. `phases.csv` and `ground_truth.csv` may be
/// missing (empty), `summary.json` too (then [`RunRecord::neural`](cogmap_pipeline::RunRecord::neural) is `None`).
///
/// # Errors
/// [`RecordError::Io`] for a missing `experiences.csv`, `links.csv` or `actions.csv`;
/// [`RecordError::Parse`] naming file and line.
pub fn read_dir(dir: &Path) -> Result<RunRecord, RecordError> {
    let experiences = read_csv(&dir.join("experiences.csv"), EXPERIENCES, true, |f| {
        Ok(Experience {
            id: f.u32(0)?,
            stamp: f.stamp(1)?,
            pose: Pose2::new(f.f64(2)?, f.f64(3)?, f.f64(4)?),
            created: Pose2::new(f.f64(5)?, f.f64(6)?, f.f64(7)?),
        })
    })?;
    let links = read_csv(&dir.join("links.csv"), LINKS, true, |f| {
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
        })
    })?;
    let actions = read_csv(&dir.join("actions.csv"), ACTIONS, true, |f| {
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
    })?;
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
    let phases = read_csv(&phases_path, &header, false, |f| {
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
    })?;
    let ground_truth = read_csv(&dir.join("ground_truth.csv"), GROUND_TRUTH, false, |f| {
        Ok(GroundTruthSample { stamp: f.stamp(0)?, pose: Pose2::new(f.f64(1)?, f.f64(2)?, f.f64(3)?) })
    })?;
    let summary_path = dir.join("summary.json");
    let neural = match std::fs::read_to_string(&summary_path) {
        Ok(text) => {
            let s: Summary = serde_json::from_str(&text).map_err(|e| RecordError::Parse {
                path: summary_path.clone(),
                line: e.line(),
                message: e.to_string(),
            })?;
            Some((s.neural, s.grid_modules))
        }
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => None,
        Err(source) => return Err(RecordError::Io { path: summary_path, source }),
    };
    let (neural, grid_modules) = neural.map_or((None, Vec::new()), |(n, m)| (Some(n), m));
    let closure_checks = read_csv(&dir.join("closure_checks.csv"), CLOSURE_CHECKS, false, |f| {
        let disagreement_m = f
            .get(3)?
            .split(';')
            .filter(|s| !s.is_empty())
            .map(|s| s.parse().map_err(|_| format!("column 4: {s:?} is not a number")))
            .collect::<Result<Vec<f64>, String>>()?;
        Ok(ClosureCheck { stamp: f.stamp(0)?, src_id: f.u32(1)?, dest_id: f.u32(2)?, disagreement_m })
    })?;
    Ok(RunRecord { experiences, links, phases, actions, ground_truth, neural, grid_modules, closure_checks })
}

/// Writes the run directory (created if missing) and returns the files written.
///
/// # Errors
/// [`RecordError::Io`] naming the file.
pub fn write(run: &RunResult, dir: &Path) -> Result<Vec<PathBuf>, RecordError> {
    std::fs::create_dir_all(dir).map_err(|source| RecordError::Io { path: dir.into(), source })?;
    let mut written = vec![write_file(dir, "map.g2o", &run.g2o)?];
    for (name, text) in to_csv(&run.record) {
        written.push(write_file(dir, name, &text)?);
    }
    let summary = serde_json::to_string_pretty(&run.summary).unwrap_or_default();
    written.push(write_file(dir, "summary.json", &summary)?);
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
        s.parse().map_err(|_| format!("column {}: {s:?} is not a number", i + 1))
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
) -> Result<Vec<T>, RecordError> {
    let text = match std::fs::read_to_string(path) {
        Ok(t) => t,
        Err(e) if !required && e.kind() == std::io::ErrorKind::NotFound => return Ok(Vec::new()),
        Err(source) => return Err(RecordError::Io { path: path.into(), source }),
    };
    let err = |line, message| RecordError::Parse { path: path.into(), line, message };
    let mut lines = text.lines().enumerate();
    match lines.next() {
        Some((_, h)) if h.trim() == header => {}
        _ => return Err(err(1, format!("expected the header {header:?}"))),
    }
    lines
        .filter(|(_, l)| !l.trim().is_empty())
        .map(|(i, l)| row(&Fields(l.split(',').map(str::trim).collect())).map_err(|m| err(i + 1, m)))
        .collect()
}
