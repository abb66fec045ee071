//! Errors and warnings of the experience map.
use std::path::PathBuf;

/// Why an experience-map operation failed. When an action fails the map is unchanged.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum MapError {
    /// A [`TopologicalAction`](cogmap_core::TopologicalAction) names an experience the map does not have.
    #[error("TopologicalAction {kind}: {field} = {id} names no experience (the map has {count})")]
    UnknownExperience {
        /// The action kind (`CREATE_EDGE`, `SET_NODE`).
        kind: &'static str,
        /// The field that holds the id (`src_id` or `dest_id`).
        field: &'static str,
        /// The id.
        id: u32,
        /// How many experiences the map has.
        count: usize,
    },
    /// `CREATE_EDGE` or `SET_NODE` arrived before the first `CREATE_NODE`.
    #[error("TopologicalAction {kind} before the first CREATE_NODE: the map is empty")]
    EmptyMap {
        /// The action kind.
        kind: &'static str,
    },
    /// Reading or writing a file failed.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The I/O error.
        #[source]
        source: std::io::Error,
    },
    /// A map file is not a cogmap experience map (wrong magic, not JSON, another program's file).
    #[error("{path}: not a cogmap experience map file ({reason}); the file was left untouched")]
    Foreign {
        /// The file.
        path: PathBuf,
        /// What was found instead.
        reason: String,
    },
    /// A map file has an unsupported format version.
    #[error("{path}: experience map format version {found}, this build reads version {supported}; the file was left untouched")]
    Version {
        /// The file.
        path: PathBuf,
        /// The version in the file.
        found: u32,
        /// The version this build reads and writes.
        supported: u32,
    },
    /// A map file is truncated, malformed or internally inconsistent.
    #[error("{path}: corrupt experience map file: {reason}; the file was left untouched")]
    Corrupt {
        /// The file.
        path: PathBuf,
        /// What is wrong (serde's message with line and column, or the inconsistency).
        reason: String,
    },
    /// A g2o pose-graph file could not be parsed.
    #[error("g2o line {line}: {reason}")]
    G2o {
        /// 1-based line number.
        line: usize,
        /// What is wrong.
        reason: String,
    },
    /// A pose graph is inconsistent (an edge names a missing vertex, a non-finite value).
    #[error("pose graph: {0}")]
    Graph(String),
    /// A [`Params`](crate::Params) value is outside its range ([`Params::validate`](crate::Params::validate)).
    #[error("expmap parameter {key} = {value} must be {bound}")]
    InvalidParam {
        /// The parameter's key, as in the YAML/JSON file.
        key: &'static str,
        /// Its value.
        value: f64,
        /// The bound it breaks ("finite and > 0", …).
        bound: &'static str,
    },
}

/// A soft inconsistency the map tolerated, as OpenRatSLAM does, but that the caller should log.
/// Collected by [`ExperienceMap::take_warnings`](crate::ExperienceMap::take_warnings).
#[derive(Debug, Clone, PartialEq, Eq)]
#[non_exhaustive]
pub enum MapWarning {
    /// `CREATE_NODE` carried `dest_id = sent`, but the map appended experience `appended`: the attractor's
    /// and the map's ids are out of lockstep (OpenRatSLAM ignores the id and appends, and so do we).
    IdMismatch {
        /// The `dest_id` of the action.
        sent: u32,
        /// The id the experience got.
        appended: u32,
    },
    /// An action's `src_id` is not the map's current experience; the link is made from `src_id` with the
    /// odometry accumulated since the current experience, as OpenRatSLAM does.
    SourceNotCurrent {
        /// The `src_id` of the action.
        src_id: u32,
        /// The map's current experience.
        current: Option<u32>,
    },
}

impl std::fmt::Display for MapWarning {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            MapWarning::IdMismatch { sent, appended } => write!(
                f,
                "TopologicalAction CREATE_NODE dest_id = {sent}, but the experience map appended id {appended}: \
                 attractor and map ids are out of lockstep"
            ),
            MapWarning::SourceNotCurrent { src_id, current } => write!(
                f,
                "TopologicalAction src_id = {src_id} is not the current experience ({current:?}); linked from src_id"
            ),
        }
    }
}
