//! Restart: what each node saves so that, killed at any moment (kill -9 included) and started again
//! with the same name and parameters, it continues where it was, and how a restarted node
//! re-synchronises with the others through topics.
//!
//! All three algorithm nodes take their files from one parameter, `~map_file` (empty = nothing is
//! saved; an empty string is "no file"):
//!
//! | node | file | saved |
//! |---|---|---|
//! | experience_map | `<map_file>` ([`cogmap_expmap::ExperienceMap::save`]) | every `~save_period` s when changed, and at shutdown |
//! | attractor | `<map_file>.attractor` ([`AttractorState`]) | before any action is published, every `~save_period` s, at shutdown |
//! | local_view | `<map_file>.templates` ([`TemplateJournal`]) | each new template appended before it is published |
//!
//! Every file is replaced atomically (a temporary file renamed over it) or only appended to, so a
//! kill leaves the old or the new state, never a mix. The attractor saves *before* it publishes, so
//! its state always holds every action the map may have applied; the local view likewise, so a
//! template id is never given to two views.
//!
//! Re-synchronising (the experience map may be behind the attractor: it lost what it applied since
//! its last save, and what was sent while it was down):
//! 1. the map starts, loads `<map_file>`, holds its action input, and publishes
//!    [`Topics::map_sync`](crate::topics::Topics::map_sync) (latched): its experience count and the
//!    stamp of its last applied action;
//! 2. the attractor sends again every action it emitted after that stamp, then answers on
//!    [`Topics::attractor_sync`](crate::topics::Topics::attractor_sync) with its last action's stamp;
//! 3. the map releases its input once it has that action ([`cogmap_pipeline::MapStage::hold`]); actions
//!    it already has are dropped ([`cogmap_pipeline::MapStage::push_action`]), and a replayed
//!    CREATE_EDGE that was its last action is answered with its correction again, so an attractor
//!    restarted while waiting for a correction gets it.
//!
//! When each step is taken (the map's hold and how long it waits, the attractor's re-sending of an
//! unanswered CREATE_EDGE, the periodic saves) is decided by the loops of [`crate::schedule`].
//!
//! What a restart cannot recover is the input that arrived while the node was down: odometry and
//! images are not replayed, so the map's links across the downtime span it as one step, and no
//! template is made for the images the local view missed.
use cogmap_attractor::Params;
use cogmap_core::OdometryParams;
use cogmap_pipeline::{AttractorStage, ViewStage};
use serde::{Deserialize, Serialize};
use std::io::{Read, Write};
use std::path::{Path, PathBuf};

/// Why a state file could not be used. Every message names the file; a file that fails to load is
/// never written over.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum StateError {
    /// Reading or writing failed.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The OS error.
        source: std::io::Error,
    },
    /// The file is not a state file this build reads, or is damaged.
    #[error("{path}: {reason}; the file was left untouched")]
    Corrupt {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        reason: String,
    },
}

fn io(path: &Path) -> impl FnOnce(std::io::Error) -> StateError + '_ {
    move |source| StateError::Io { path: path.to_path_buf(), source }
}

fn corrupt(path: &Path, reason: impl Into<String>) -> StateError {
    StateError::Corrupt { path: path.to_path_buf(), reason: reason.into() }
}

/// `<map_file><suffix>`: the companion file of another node.
pub fn companion(map_file: &Path, suffix: &str) -> PathBuf {
    let mut s = map_file.as_os_str().to_owned();
    s.push(suffix);
    PathBuf::from(s)
}

/// Writes `bytes` to `path` atomically: a temporary file beside it, renamed over it. Survives a kill
/// of the process at any moment (the rename is atomic); with `durable` the data is also flushed to
/// disk before the rename (for power loss; slower).
///
/// # Errors
/// The OS error, naming `path`; the temporary file is removed.
pub fn write_atomic(path: &Path, bytes: &[u8], durable: bool) -> Result<(), StateError> {
    let name = path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_else(|| "state".into());
    let tmp = path.with_file_name(format!(".{name}.tmp{}", std::process::id()));
    let write = || -> std::io::Result<()> {
        let mut f = std::fs::File::create(&tmp)?;
        f.write_all(bytes)?;
        if durable {
            f.sync_all()?;
        }
        std::fs::rename(&tmp, path)
    };
    write().map_err(|e| {
        let _ = std::fs::remove_file(&tmp);
        io(path)(e)
    })
}

/// The `format` of an attractor state file.
pub const ATTRACTOR_FORMAT: &str = "cogmap-attractor-state";
/// Its version.
pub const ATTRACTOR_VERSION: u32 = 3;

#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct AttractorFile<S> {
    format: String,
    version: u32,
    stage: S,
}

/// The attractor node's state file: the whole [`AttractorStage`] as JSON.
#[derive(Debug, Clone)]
pub struct AttractorState {
    path: PathBuf,
}

impl AttractorState {
    /// The state file at `path`.
    pub fn new(path: PathBuf) -> Self {
        AttractorState { path }
    }

    /// The file.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// The saved stage, `None` when there is no file.
    ///
    /// # Errors
    /// [`StateError::Corrupt`] for a file that does not parse, is another format or version, or was
    /// saved with other attractor or odometry parameters than `params` and `odometry`.
    pub fn load(&self, params: &Params, odometry: &OdometryParams) -> Result<Option<AttractorStage>, StateError> {
        let bytes = match std::fs::read(&self.path) {
            Ok(b) => b,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(None),
            Err(e) => return Err(io(&self.path)(e)),
        };
        let head: AttractorFile<serde::de::IgnoredAny> = serde_json::from_slice(&bytes)
            .map_err(|e| corrupt(&self.path, format!("not an attractor state file: {e}")))?;
        if head.format != ATTRACTOR_FORMAT || head.version != ATTRACTOR_VERSION {
            return Err(corrupt(
                &self.path,
                format!(
                    "format {:?} version {}, this build reads {ATTRACTOR_FORMAT:?} version {ATTRACTOR_VERSION}",
                    head.format, head.version
                ),
            ));
        }
        let file: AttractorFile<AttractorStage> =
            serde_json::from_slice(&bytes).map_err(|e| corrupt(&self.path, e.to_string()))?;
        if file.stage.attractor().params() != params {
            return Err(corrupt(&self.path, "saved with other ~attractor parameters than this node's"));
        }
        if file.stage.attractor().odometry_params() != odometry {
            return Err(corrupt(&self.path, "saved with other ~odometry parameters than this node's"));
        }
        Ok(Some(file.stage))
    }

    /// Saves `stage` atomically (`durable`: flushed to disk too).
    ///
    /// # Errors
    /// [`StateError::Io`] naming the file.
    pub fn save(&self, stage: &AttractorStage, durable: bool) -> Result<(), StateError> {
        let file = AttractorFile { format: ATTRACTOR_FORMAT.into(), version: ATTRACTOR_VERSION, stage };
        let bytes = serde_json::to_vec(&file).map_err(|e| corrupt(&self.path, format!("cannot encode: {e}")))?;
        write_atomic(&self.path, &bytes, durable)
    }
}

/// The first bytes of a template journal.
pub const JOURNAL_MAGIC: &[u8; 8] = b"CMVTJ01\n";

/// The local view node's template journal: an append-only file of every template, each written
/// before its id is published. Layout: [`JOURNAL_MAGIC`], `u32` LE width and height, then per
/// template its mean (`f64` LE) and `width × height` pixels (`u16` LE). A record cut short by a kill
/// is dropped (and cut off the file) when the journal is opened.
#[derive(Debug)]
pub struct TemplateJournal {
    path: PathBuf,
    file: std::fs::File,
    written: usize,
}

impl TemplateJournal {
    /// Opens (or creates) the journal at `path` and restores its templates into `stage`, which must
    /// have none yet. Returns the journal and the number of templates restored.
    ///
    /// # Errors
    /// [`StateError::Corrupt`] for another file, another template size, or a template the stage
    /// refuses; [`StateError::Io`].
    pub fn open(path: PathBuf, stage: &mut ViewStage) -> Result<(Self, usize), StateError> {
        let p = stage.cells().params();
        let (w, h) = (p.template_x_size, p.template_y_size);
        let n = w as usize * h as usize;
        let header: Vec<u8> = [&JOURNAL_MAGIC[..], &w.to_le_bytes(), &h.to_le_bytes()].concat();
        let mut bytes = Vec::new();
        match std::fs::File::open(&path) {
            Ok(mut f) => {
                f.read_to_end(&mut bytes).map_err(io(&path))?;
            }
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => {}
            Err(e) => return Err(io(&path)(e)),
        }
        let mut restored = 0;
        let mut good = header.len();
        if bytes.is_empty() {
            write_atomic(&path, &header, false)?;
        } else {
            if bytes.len() < header.len() || bytes[..8] != JOURNAL_MAGIC[..] {
                return Err(corrupt(&path, "not a cogmap template journal"));
            }
            if bytes[..header.len()] != header[..] {
                return Err(corrupt(&path, format!("templates of another size (this node: {w} x {h})")));
            }
            let record = 8 + 2 * n;
            let mut pixels = vec![0u16; n];
            while good + record <= bytes.len() {
                let r = &bytes[good..good + record];
                let mut mean = [0u8; 8];
                mean.copy_from_slice(&r[..8]);
                for (k, px) in pixels.iter_mut().enumerate() {
                    *px = u16::from_le_bytes([r[8 + 2 * k], r[9 + 2 * k]]);
                }
                stage
                    .restore_template(&pixels, f64::from_le_bytes(mean))
                    .map_err(|e| corrupt(&path, format!("template {restored}: {e}")))?;
                restored += 1;
                good += record;
            }
        }
        let file = std::fs::OpenOptions::new().write(true).open(&path).map_err(io(&path))?;
        file.set_len(good as u64).map_err(io(&path))?; // a record cut short by a kill
        let mut journal = TemplateJournal { path, file, written: restored };
        journal.seek_end()?;
        Ok((journal, restored))
    }

    fn seek_end(&mut self) -> Result<(), StateError> {
        use std::io::Seek;
        self.file.seek(std::io::SeekFrom::End(0)).map(|_| ()).map_err(io(&self.path))
    }

    /// The file.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Appends every template of `stage` not yet in the journal (call it before publishing a
    /// template id the journal may not have).
    ///
    /// # Errors
    /// [`StateError::Io`] naming the file.
    pub fn append_new(&mut self, stage: &ViewStage) -> Result<(), StateError> {
        let cells = stage.cells();
        let mut buf = Vec::new();
        while self.written < cells.template_count() {
            let id = self.written as u32;
            let (Some(px), Some(mean)) = (cells.template(id), cells.template_mean(id)) else { break };
            buf.extend_from_slice(&mean.to_le_bytes());
            for p in px {
                buf.extend_from_slice(&p.to_le_bytes());
            }
            self.written += 1;
        }
        if !buf.is_empty() {
            self.file.write_all(&buf).map_err(io(&self.path))?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)] // test code: a failed unwrap is a failed test
    use super::*;
    use cogmap_core::{ActionKind, Odometry, Stamp, ViewTemplate};

    fn view_stage() -> ViewStage {
        ViewStage::new(cogmap_view::Params::default()).unwrap()
    }

    /// Three distinct templates, as pixels and means.
    fn templates(stage: &ViewStage) -> Vec<(Vec<u16>, f64)> {
        let p = stage.cells().params();
        let n = p.template_x_size as usize * p.template_y_size as usize;
        (0..3u16)
            .map(|k| ((0..n).map(|i| (i as u16).wrapping_mul(97 + k * 13)).collect(), 0.25 + 0.1 * f64::from(k)))
            .collect()
    }

    #[test]
    fn the_template_journal_restores_every_template_and_drops_a_torn_record() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("map.json.templates");
        let mut stage = view_stage();
        let (mut j, n) = TemplateJournal::open(path.clone(), &mut stage).unwrap();
        assert_eq!(n, 0);
        let ts = templates(&stage);
        for (px, mean) in &ts {
            stage.restore_template(px, *mean).unwrap();
            j.append_new(&stage).unwrap();
        }
        j.append_new(&stage).unwrap(); // nothing new: nothing written
        drop(j);
        let full = std::fs::read(&path).unwrap();
        let record = (full.len() - 16) / 3;
        assert_eq!(full.len(), 16 + 3 * record);
        // A kill in the middle of the third record.
        std::fs::write(&path, &full[..full.len() - record / 2]).unwrap();
        let mut again = view_stage();
        let (mut j, n) = TemplateJournal::open(path.clone(), &mut again).unwrap();
        assert_eq!((n, again.cells().template_count()), (2, 2), "the torn record is dropped");
        for id in 0..2u32 {
            assert_eq!(again.cells().template(id).unwrap(), &ts[id as usize].0[..]);
            assert_eq!(again.cells().template_mean(id), Some(ts[id as usize].1));
        }
        assert_eq!(std::fs::metadata(&path).unwrap().len() as usize, 16 + 2 * record, "and cut off the file");
        again.restore_template(&ts[2].0, ts[2].1).unwrap();
        j.append_new(&again).unwrap();
        assert_eq!(std::fs::read(&path).unwrap(), full, "appending again gives the uninterrupted journal");
    }

    #[test]
    fn a_foreign_or_mismatched_journal_is_refused_and_kept() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("x.templates");
        std::fs::write(&path, b"{\"format\": 1}").unwrap();
        let e = TemplateJournal::open(path.clone(), &mut view_stage()).unwrap_err().to_string();
        assert!(e.contains("x.templates") && e.contains("not a cogmap template journal"), "{e}");
        let mut bytes = JOURNAL_MAGIC.to_vec();
        bytes.extend_from_slice(&7u32.to_le_bytes());
        bytes.extend_from_slice(&5u32.to_le_bytes());
        std::fs::write(&path, &bytes).unwrap();
        let e = TemplateJournal::open(path.clone(), &mut view_stage()).unwrap_err().to_string();
        assert!(e.contains("another size"), "{e}");
        assert_eq!(std::fs::read(&path).unwrap(), bytes, "left untouched");
    }

    #[test]
    fn the_attractor_state_round_trips_and_refuses_other_parameters() {
        let dir = tempfile::tempdir().unwrap();
        let state = AttractorState::new(companion(&dir.path().join("map.json"), ".attractor"));
        assert!(state.path().ends_with("map.json.attractor"));
        let params = Params::default();
        assert!(state.load(&params, &OdometryParams::default()).unwrap().is_none(), "no file: start afresh");
        let mut stage = AttractorStage::new(params.clone(), OdometryParams::default());
        for k in 0..6 {
            let t = Stamp::from_secs_f64(0.1 * f64::from(k));
            stage.push_odometry(Odometry::new(t, 0.2, 0.1));
            stage.push_template(ViewTemplate { stamp: t, id: k as u32, relative_rad: 0.0 });
        }
        let actions = stage.poll();
        assert!(!actions.is_empty());
        state.save(&stage, true).unwrap();
        let back = state.load(&params, &OdometryParams::default()).unwrap().unwrap();
        assert_eq!(back.actions_after(None), &actions[..]);
        assert_eq!(back.attractor().experiences(), stage.attractor().experiences());
        assert_eq!(back.attractor().phases(), stage.attractor().phases());
        let other = Params { energy: params.energy * 2.0, ..params.clone() };
        let e = state.load(&other, &OdometryParams::default()).unwrap_err().to_string();
        assert!(e.contains("map.json.attractor") && e.contains("other ~attractor parameters"), "{e}");
        let east = OdometryParams { exp_initial_em_deg: 0.0, ..OdometryParams::default() };
        let e = state.load(&params, &east).unwrap_err().to_string();
        assert!(e.contains("other ~odometry parameters"), "{e}");
        std::fs::write(state.path(), b"{\"format\":\"x\",\"version\":1,\"stage\":0}").unwrap();
        assert!(state
            .load(&Params::default(), &OdometryParams::default())
            .unwrap_err()
            .to_string()
            .contains("this build reads"));
    }

    /// Three laps of a circle, the same template at each place every lap: the attractor closes loops
    /// (with `closure_keeps_odometry`, the default, it then follows the matched experience and keeps
    /// dead-reckoned phases); the map's corrections come back as in the pipeline. Returns every action.
    fn drive(
        stage: &mut AttractorStage,
        map: &mut cogmap_pipeline::MapStage,
        steps: std::ops::Range<u32>,
    ) -> Vec<cogmap_core::TopologicalAction> {
        let mut all = Vec::new();
        for k in steps {
            let t = Stamp::from_secs_f64(0.2 * f64::from(k + 1));
            let o = Odometry::new(t, 0.3, 2.0 * std::f64::consts::PI / 8.0);
            stage.push_odometry(o);
            map.push_odometry(o);
            stage.push_template(ViewTemplate { stamp: t, id: k % 40, relative_rad: 0.0 });
            loop {
                let actions = stage.poll();
                let mut corrections: Vec<_> = actions.iter().filter_map(|a| map.push_action(*a)).collect();
                corrections.extend(map.flush());
                all.extend(actions.iter().copied());
                let quiet = actions.is_empty() && corrections.is_empty();
                corrections.into_iter().for_each(|c| stage.push_correction(c));
                if quiet {
                    break;
                }
            }
        }
        all
    }

    #[test]
    fn a_restarted_attractor_continues_exactly_after_loop_closures() {
        let dir = tempfile::tempdir().unwrap();
        let state = AttractorState::new(dir.path().join("map.json.attractor"));
        let params = Params::default();
        assert!(OdometryParams::default().closure_keeps_odometry, "the default keeps odometry through a closure");
        let map_params = cogmap_expmap::Params::default();
        let (mut a, mut map_a) = (
            AttractorStage::new(params.clone(), OdometryParams::default()),
            cogmap_pipeline::MapStage::new(map_params.clone(), OdometryParams::default()),
        );
        let whole = drive(&mut a, &mut map_a, 0..120);
        let (mut b, mut map_b) = (
            AttractorStage::new(params.clone(), OdometryParams::default()),
            cogmap_pipeline::MapStage::new(map_params, OdometryParams::default()),
        );
        let mut split = drive(&mut b, &mut map_b, 0..70);
        assert!(
            split.iter().any(|a| a.kind == ActionKind::CreateEdge),
            "a loop closure before the restart: {} actions",
            split.len()
        );
        state.save(&b, true).unwrap();
        drop(b);
        let mut b = state.load(&params, &OdometryParams::default()).unwrap().unwrap();
        split.extend(drive(&mut b, &mut map_b, 70..120));
        assert_eq!(split, whole, "the same actions as without the restart");
        assert_eq!(serde_json::to_value(&b).unwrap(), serde_json::to_value(&a).unwrap(), "the same state, every field");
        assert_eq!(b.attractor().phases(), a.attractor().phases());
    }
}
