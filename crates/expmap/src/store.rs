//! Saving and loading the whole map: JSON with a format name, version and checksum, written
//! atomically, range-checked on load.
use crate::error::MapError;
use crate::map::{Accumulator, Experience, ExperienceMap, Link};
use crate::noise::NoiseModel;
use crate::params::Params;
use cogmap_core::{OdometryClock, OdometryParams, Stamp};
use serde::{Deserialize, Serialize};
use std::io::Write;
use std::path::{Path, PathBuf};

/// The `format` value every map file carries.
pub const FORMAT: &str = "cogmap-expmap";
/// The format version this build writes and reads (2: a checksum and the last action's stamp).
pub const VERSION: u32 = 2;

/// Largest coordinate or link length a map file may hold, metres: far beyond any robot's range, far
/// below where `f64` arithmetic on poses loses centimetres.
pub const MAX_METRES: f64 = 1.0e6;
/// Largest time a link or the accumulator may span, seconds (about 116 days).
pub const MAX_SECONDS: f64 = 1.0e7;

#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct MapFile {
    format: String,
    version: u32,
    /// [`checksum`] of `body`, 16 hex digits.
    checksum: String,
    body: Body,
}

#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct Body {
    experiences: Vec<Experience>,
    links: Vec<Link>,
    current: Option<u32>,
    /// The experience the accumulators count from when it is not `current` (absent: `current`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    anchor: Option<u32>,
    accumulator: Accumulator,
    clock: OdometryClock,
    last_action: Option<Stamp>,
    /// The links' variance factors ([`crate::noise`]; absent: none estimated yet).
    #[serde(default, skip_serializing_if = "is_default_noise")]
    noise: NoiseModel,
}

fn is_default_noise(n: &NoiseModel) -> bool {
    *n == NoiseModel::default()
}

/// FNV-1a (64 bit) of the body's JSON as this build writes it. Numbers are written in their shortest
/// round-trip form, so re-encoding what was read gives the same bytes unless a value changed: a
/// flipped digit anywhere in the body changes the checksum.
fn checksum(body: &Body) -> Result<String, serde_json::Error> {
    let bytes = serde_json::to_vec(body)?;
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for b in bytes {
        h ^= u64::from(b);
        h = h.wrapping_mul(0x0000_0100_0000_01b3);
    }
    Ok(format!("{h:016x}"))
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
    /// odometry clock, last action's stamp) to `path` as JSON with a [`VERSION`] and a checksum,
    /// atomically: a temporary file in the same folder, flushed to disk, then renamed over `path`. A
    /// crash (or kill -9) at any moment leaves either the old or the new file.
    ///
    /// # Errors
    /// [`MapError::Io`] naming the file.
    pub fn save(&self, path: &Path) -> Result<(), MapError> {
        let body = Body {
            experiences: self.experiences.clone(),
            links: self.links.clone(),
            current: self.current,
            anchor: self.anchor,
            accumulator: self.accum,
            clock: self.clock.clone(),
            last_action: self.last_action,
            noise: self.noise,
        };
        let checksum = checksum(&body).map_err(|e| corrupt(path, format!("cannot encode: {e}")))?;
        let file = MapFile { format: FORMAT.to_string(), version: VERSION, checksum, body };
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

    /// Loads a map saved by [`save`](Self::save), with `params` and `odometry` (parameters are not stored in
    /// the file).
    ///
    /// # Errors
    /// [`MapError::Io`] if the file cannot be read, [`MapError::Foreign`] if it is not a cogmap map file,
    /// [`MapError::Version`] for another format version, [`MapError::Corrupt`] if it is truncated,
    /// malformed, fails its checksum, or holds values out of range (non-finite, beyond
    /// [`MAX_METRES`] or [`MAX_SECONDS`], ids not consecutive, a link to a missing experience,
    /// stamps going back). Every message names the file and what is wrong; the file is never modified.
    pub fn load(path: &Path, params: Params, odometry: OdometryParams) -> Result<ExperienceMap, MapError> {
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
        let sum = checksum(&file.body).map_err(|e| corrupt(path, e.to_string()))?;
        if sum != file.checksum {
            return Err(corrupt(
                path,
                format!("checksum {} in the file, {sum} computed: the file was modified or damaged", file.checksum),
            ));
        }
        check(&file.body).map_err(|reason| corrupt(path, reason))?;
        let b = file.body;
        let mut map = ExperienceMap::from_parts(
            (params, odometry),
            b.experiences,
            b.links,
            b.current,
            b.accumulator,
            b.clock,
            b.last_action,
        );
        map.anchor = b.anchor;
        let (lo, hi) = crate::noise::FACTOR_RANGE;
        if let Some(f) = b.noise.factors.iter().find(|f| !(lo..=hi).contains(*f)) {
            return Err(corrupt(path, format!("noise.factors holds {f}, outside [{lo:e}, {hi:e}]")));
        }
        map.noise = b.noise;
        Ok(map)
    }

    /// [`load`](Self::load) if `path` exists, otherwise a new empty map: what a node does on start.
    ///
    /// # Errors
    /// As [`load`](Self::load); a node should stop rather than overwrite a file it could not read.
    pub fn load_or_new(path: &Path, params: Params, odometry: OdometryParams) -> Result<ExperienceMap, MapError> {
        match path.try_exists() {
            Ok(true) => ExperienceMap::load(path, params, odometry),
            Ok(false) => Ok(ExperienceMap::new(params, odometry)),
            Err(e) => Err(io(path, e)),
        }
    }
}

fn check(file: &Body) -> Result<(), String> {
    let metres = |v: f64| v.is_finite() && v.abs() <= MAX_METRES;
    let angle = |v: f64| v.is_finite() && v.abs() <= std::f64::consts::PI + 1e-9;
    let seconds = |v: f64| v.is_finite() && (0.0..=MAX_SECONDS).contains(&v);
    let n = file.experiences.len();
    let mut previous = None;
    for (k, e) in file.experiences.iter().enumerate() {
        if e.id as usize != k {
            return Err(format!("experiences[{k}] has id {}, expected {k} (ids are consecutive)", e.id));
        }
        for (what, p) in [("pose", e.pose), ("created", e.created)] {
            if !metres(p.x) || !metres(p.y) || !angle(p.theta) {
                return Err(format!(
                    "experience {k}: {what} ({:?}, {:?}, {:?}) out of range (finite, |x|, |y| <= {MAX_METRES} m, |theta| <= pi)",
                    p.x, p.y, p.theta
                ));
            }
        }
        if previous > Some(e.stamp) {
            return Err(format!("experience {k}: stamp {} before the previous experience's", e.stamp));
        }
        previous = Some(e.stamp);
    }
    for (k, l) in file.links.iter().enumerate() {
        if l.from as usize >= n || l.to as usize >= n {
            return Err(format!("links[{k}] joins {} -> {}, but there are {n} experiences", l.from, l.to));
        }
        if !metres(l.d) || l.d < 0.0 || !angle(l.heading_rad) || !angle(l.facing_rad) || !seconds(l.delta_time_s) {
            return Err(format!(
                "links[{k}] ({} -> {}): d {:?}, heading {:?}, facing {:?}, time {:?} s out of range",
                l.from, l.to, l.d, l.heading_rad, l.facing_rad, l.delta_time_s
            ));
        }
        let o = &l.information;
        let symmetric = (0..3).all(|r| (0..3).all(|c| o[r][c] == o[c][r]));
        if !o.iter().flatten().all(|v| v.is_finite()) || !symmetric || (0..3).any(|r| o[r][r] < 0.0) {
            return Err(format!(
                "links[{k}] ({} -> {}): information {:?} is not a finite symmetric matrix with a non-negative diagonal",
                l.from, l.to, o
            ));
        }
    }
    for (name, id) in [("current", file.current), ("anchor", file.anchor)] {
        if let Some(c) = id.filter(|&c| c as usize >= n) {
            return Err(format!("{name} experience {c}, but there are {n} experiences"));
        }
    }
    let a = &file.accumulator;
    if !metres(a.x) || !metres(a.y) || !angle(a.facing) || !seconds(a.time_s) {
        return Err(format!("accumulator ({:?}, {:?}, {:?}, {:?} s) out of range", a.x, a.y, a.facing, a.time_s));
    }
    if file.last_action < previous {
        return Err("last action's stamp before the last experience's".into());
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)] // test code: a failed unwrap is a failed test
    use super::*;
    use cogmap_core::{ActionKind, Odometry, TopologicalAction};

    fn map() -> ExperienceMap {
        let mut m = ExperienceMap::new(Params::default(), OdometryParams::default());
        for k in 0..4u32 {
            m.on_odometry(&Odometry::new(Stamp(i64::from(k) * 100_000_000), 0.2, 0.1));
            let a = TopologicalAction {
                stamp: Stamp(i64::from(k) * 100_000_000 + 1),
                kind: ActionKind::CreateNode,
                src_id: k.saturating_sub(1),
                dest_id: k,
                relative_rad: 0.0,
            };
            m.on_action(&a).unwrap();
        }
        m
    }

    /// Saves `map()`, edits its body with `edit`, seals it with a valid checksum: only the range
    /// checks can catch it.
    fn resealed(dir: &Path, edit: impl Fn(&mut serde_json::Value)) -> PathBuf {
        let path = dir.join("map.json");
        map().save(&path).unwrap();
        let mut file: MapFile = serde_json::from_slice(&std::fs::read(&path).unwrap()).unwrap();
        let mut body = serde_json::to_value(&file.body).unwrap();
        edit(&mut body);
        file.body = serde_json::from_value(body).unwrap();
        file.checksum = checksum(&file.body).unwrap();
        std::fs::write(&path, serde_json::to_vec(&file).unwrap()).unwrap();
        path
    }

    fn refused(path: &Path, expect: &str) {
        let before = std::fs::read(path).unwrap();
        let msg = ExperienceMap::load(path, Params::default(), OdometryParams::default()).unwrap_err().to_string();
        assert!(msg.contains(&path.display().to_string()) && msg.contains(expect), "{msg}");
        assert_eq!(std::fs::read(path).unwrap(), before, "the file is untouched");
    }

    #[test]
    fn values_out_of_range_are_refused_even_with_a_valid_checksum() {
        let dir = tempfile::tempdir().unwrap();
        let d = dir.path();
        let ok = resealed(d, |_| {});
        assert_eq!(
            ExperienceMap::load(&ok, Params::default(), OdometryParams::default()).unwrap(),
            map(),
            "resealing alone changes nothing"
        );
        refused(&resealed(d, |b| b["experiences"][2]["pose"]["x"] = 1e308.into()), "experience 2: pose (1e308");
        refused(&resealed(d, |b| b["experiences"][1]["created"]["theta"] = 7.0.into()), "experience 1: created");
        refused(&resealed(d, |b| b["experiences"][3]["id"] = 5.into()), "experiences[3] has id 5, expected 3");
        refused(&resealed(d, |b| b["links"][0]["to"] = 42.into()), "links[0] joins 0 -> 42, but there are 4");
        refused(&resealed(d, |b| b["links"][1]["d"] = (-1.0).into()), "links[1] (1 -> 2): d -1.0");
        refused(&resealed(d, |b| b["links"][1]["delta_time_s"] = 1e9.into()), "links[1]");
        refused(&resealed(d, |b| b["accumulator"]["x"] = 2e6.into()), "accumulator (2000000.0");
        refused(&resealed(d, |b| b["current"] = 9.into()), "current experience 9");
        refused(&resealed(d, |b| b["anchor"] = 4.into()), "anchor experience 4, but there are 4");
        refused(&resealed(d, |b| b["links"][2]["information"][0][0] = (-1.0).into()), "links[2] (2 -> 3): information");
        refused(&resealed(d, |b| b["links"][0]["information"][0][1] = 0.5.into()), "not a finite symmetric matrix");
        refused(&resealed(d, |b| b["experiences"][1]["stamp"] = 0.into()), "before the previous experience");
    }
}
