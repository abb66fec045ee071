use std::path::PathBuf;

/// Why a simulation could not be set up or written.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum SimError {
    /// An option has a value outside its domain; `option` names the CLI flag / config key.
    #[error("invalid option {option}: {reason}")]
    InvalidOption {
        /// The flag or config key, e.g. `--duration`.
        option: &'static str,
        /// What is wrong with the value.
        reason: String,
    },
    /// The `--trajectory` file could not be read.
    #[error("cannot read trajectory file {}", path.display())]
    TrajectoryIo {
        /// The file.
        path: PathBuf,
        /// The I/O error.
        source: std::io::Error,
    },
    /// A line of the `--trajectory` file is not `bag_t,stamp,x,y,yaw` numbers.
    #[error("trajectory file {}, line {line}: {reason}", path.display())]
    TrajectoryParse {
        /// The file.
        path: PathBuf,
        /// 1-based line number.
        line: usize,
        /// What is wrong.
        reason: String,
    },
    /// The trajectory cannot be driven in a rat-scale maze (too short, jumps, too large).
    #[error("trajectory file {}: {reason}", path.display())]
    TrajectoryUnusable {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        reason: String,
    },
    /// The generated motion left its corridor (a bug in the route follower, reported, not hidden).
    #[error("robot left the maze at t = {t:.2} s ({x:.3}, {y:.3}): {distance:.3} m from the nearest centre line")]
    LeftMaze {
        /// Seconds since the start.
        t: f64,
        /// x, metres.
        x: f64,
        /// y, metres.
        y: f64,
        /// Distance to the road centre line, metres.
        distance: f64,
    },
    /// The output bag or side file could not be written.
    #[error("cannot write {}", path.display())]
    Output {
        /// The file.
        path: PathBuf,
        /// The underlying error.
        source: Box<dyn std::error::Error + Send + Sync>,
    },
    /// JPEG encoding failed.
    #[error("JPEG encoding of camera frame {frame} failed")]
    Encode {
        /// Frame index.
        frame: usize,
        /// The encoder's error.
        source: image::ImageError,
    },
}
