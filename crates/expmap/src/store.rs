//! Saving and loading the whole map: JSON with a format name and version, written atomically.
use crate::error::MapError;
use crate::map::{Accumulator, Experience, ExperienceMap, Link};
use crate::params::Params;
use cogmap_core::OdometryClock;
use serde::{Deserialize, Serialize};
use std::io::Write;
use std::path::{Path, PathBuf};

/// The `format` value every map file carries.
pub const FORMAT: &str = "cogmap-expmap";
/// The format version this build writes and reads.
pub const VERSION: u32 = 1;

#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct MapFile {
    format: String,
    version: u32,
    experiences: Vec<Experience>,
    links: Vec<Link>,
    current: Option<u32>,
    /// The experience the accumulators count from when it is not `current` (absent: `current`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    anchor: Option<u32>,
    accumulator: Accumulator,
    clock: OdometryClock,
}

#[derive(Deserialize)]
struct Header {
    format: Option<String>,
    version: Option<u32>,
}

fn corrupt(path: &Path, reason: impl Into<String>) -> MapError {
    MapError::Corrupt { path: path.to_path_buf(), reason: reason.into() }
}

fn io(path: &Path, source: std::io::Error) -> MapError {
    MapError::Io { path: path.to_path_buf(), source }
}

impl ExperienceMap {
    /// Writes the whole map (experiences, links, creation poses, accumulators, current experience,
    /// odometry clock) to `path` as JSON, atomically: a temporary file in the same folder, flushed to
    /// disk, then renamed over `path`. A crash leaves either the old or the new file.
    ///
    /// # Errors
    /// [`MapError::Io`] naming the file.
    pub fn save(&self, path: &Path) -> Result<(), MapError> {
        let file = MapFile {
            format: FORMAT.to_string(),
            version: VERSION,
            experiences: self.experiences.clone(),
            links: self.links.clone(),
            current: self.current,
            anchor: self.anchor,
            accumulator: self.accum,
            clock: self.clock.clone(),
        };
        let bytes = serde_json::to_vec(&file).map_err(|e| corrupt(path, format!("cannot encode: {e}")))?;
        let name = path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_else(|| "map".into());
        let tmp: PathBuf = path.with_file_name(format!(".{name}.tmp{}", std::process::id()));
        let write = || -> std::io::Result<()> {
            let mut f = std::fs::File::create(&tmp)?;
            f.write_all(&bytes)?;
            f.sync_all()?;
            std::fs::rename(&tmp, path)
        };
        write().map_err(|e| {
            let _ = std::fs::remove_file(&tmp);
            io(path, e)
        })
    }

    /// Loads a map saved by [`save`](Self::save), with `params` (parameters are not stored in the file).
    ///
    /// # Errors
    /// [`MapError::Io`] if the file cannot be read, [`MapError::Foreign`] if it is not a cogmap map file,
    /// [`MapError::Version`] for another format version, [`MapError::Corrupt`] if it is truncated,
    /// malformed or inconsistent (a link to a missing experience, ids out of order, …). Every message
    /// names the file; the file is never modified.
    pub fn load(path: &Path, params: Params) -> Result<ExperienceMap, MapError> {
        let bytes = std::fs::read(path).map_err(|e| io(path, e))?;
        let first = bytes.iter().find(|b| !b.is_ascii_whitespace());
        match first {
            None => return Err(corrupt(path, "the file is empty")),
            Some(b'{') => {}
            Some(_) => return Err(MapError::Foreign { path: path.to_path_buf(), reason: "not a JSON object".into() }),
        }
        let header: Header = serde_json::from_slice(&bytes).map_err(|e| {
            if e.is_eof() {
                corrupt(path, format!("truncated ({e})"))
            } else {
                corrupt(path, e.to_string())
            }
        })?;
        if header.format.as_deref() != Some(FORMAT) {
            let reason = match header.format {
                Some(f) => format!("format {f:?}, expected {FORMAT:?}"),
                None => format!("no \"format\": {FORMAT:?} field"),
            };
            return Err(MapError::Foreign { path: path.to_path_buf(), reason });
        }
        match header.version {
            Some(VERSION) => {}
            Some(found) => return Err(MapError::Version { path: path.to_path_buf(), found, supported: VERSION }),
            None => return Err(corrupt(path, "no \"version\" field")),
        }
        let file: MapFile = serde_json::from_slice(&bytes).map_err(|e| corrupt(path, e.to_string()))?;
        check(&file).map_err(|reason| corrupt(path, reason))?;
        let mut map =
            ExperienceMap::from_parts(params, file.experiences, file.links, file.current, file.accumulator, file.clock);
        map.anchor = file.anchor;
        Ok(map)
    }

    /// [`load`](Self::load) if `path` exists, otherwise a new empty map: what a node does on start.
    ///
    /// # Errors
    /// As [`load`](Self::load); a node should stop rather than overwrite a file it could not read.
    pub fn load_or_new(path: &Path, params: Params) -> Result<ExperienceMap, MapError> {
        match path.try_exists() {
            Ok(true) => ExperienceMap::load(path, params),
            Ok(false) => Ok(ExperienceMap::new(params)),
            Err(e) => Err(io(path, e)),
        }
    }
}

fn check(file: &MapFile) -> Result<(), String> {
    let n = file.experiences.len();
    for (k, e) in file.experiences.iter().enumerate() {
        if e.id as usize != k {
            return Err(format!("experiences[{k}] has id {}", e.id));
        }
        let vals = [e.pose.x, e.pose.y, e.pose.theta, e.created.x, e.created.y, e.created.theta];
        if !vals.iter().all(|v| v.is_finite()) {
            return Err(format!("experience {k} has a non-finite pose"));
        }
    }
    for (k, l) in file.links.iter().enumerate() {
        if l.from as usize >= n || l.to as usize >= n {
            return Err(format!("links[{k}] joins {} → {}, but there are {n} experiences", l.from, l.to));
        }
        if ![l.d, l.heading_rad, l.facing_rad, l.delta_time_s].iter().all(|v| v.is_finite()) {
            return Err(format!("links[{k}] has a non-finite value"));
        }
    }
    for (name, id) in [("current", file.current), ("anchor", file.anchor)] {
        if let Some(c) = id.filter(|&c| c as usize >= n) {
            return Err(format!("{name} experience {c}, but there are {n} experiences"));
        }
    }
    let a = &file.accumulator;
    if ![a.x, a.y, a.facing, a.time_s].iter().all(|v| v.is_finite()) {
        return Err("the accumulator is not finite".into());
    }
    Ok(())
}
