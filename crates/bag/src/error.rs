//! The one error type of the crate.
use cogmap_core::Stamp;
use std::io;
use std::path::PathBuf;

/// Everything that can go wrong reading or writing a bag.
///
/// Every variant names the file (and where it helps the byte offset) or the topic, time and type of
/// the message concerned, so that a message printed with `{}` is enough to find the problem.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum BagError {
    /// An I/O error on the bag file (open, read, write, rename).
    #[error("{}: {what}: {source}", path.display())]
    Io {
        /// The bag file.
        path: PathBuf,
        /// What was being done ("open", "write chunk", …).
        what: &'static str,
        /// The underlying error.
        source: io::Error,
    },
    /// The file does not start with `#ROSBAG V2.0\n`.
    #[error("{}: not a ROS bag: expected \"#ROSBAG V2.0\" at offset 0, found {found:?}", path.display())]
    BadMagic {
        /// The file.
        path: PathBuf,
        /// The first bytes of the file (lossy UTF-8).
        found: String,
    },
    /// A ROS bag of another format version (1.2, say); only 2.0 is supported.
    #[error("{}: unsupported bag format version {version} (only 2.0 is supported)", path.display())]
    UnsupportedVersion {
        /// The file.
        path: PathBuf,
        /// The version string found, e.g. `1.2`.
        version: String,
    },
    /// The file ends inside a record (a cut or still-recording bag).
    #[error("{}: truncated at offset {offset}: {what}", path.display())]
    Truncated {
        /// The file.
        path: PathBuf,
        /// Byte offset of the record (or field) that runs past the end of the file.
        offset: u64,
        /// What was being read.
        what: String,
    },
    /// A record is malformed: a missing or duplicated header field, a bad op code, a length running past the
    /// end of its record, an index that points outside the file.
    #[error("{}: corrupt record at offset {offset}: {what}", path.display())]
    Corrupt {
        /// The file.
        path: PathBuf,
        /// Byte offset of the record in the file (for records inside a chunk: the chunk's offset).
        offset: u64,
        /// What was wrong.
        what: String,
    },
    /// A chunk names a compression this crate does not know.
    #[error("{}: chunk at offset {offset} has unknown compression {name:?} (known: none, bz2, lz4)", path.display())]
    UnknownCompression {
        /// The file.
        path: PathBuf,
        /// Byte offset of the chunk record.
        offset: u64,
        /// The `compression` header field.
        name: String,
    },
    /// A chunk's data does not decompress, or decompresses to another size than its header says.
    #[error("{}: chunk at offset {offset} ({compression}) does not decompress: {what}", path.display())]
    Decompress {
        /// The file.
        path: PathBuf,
        /// Byte offset of the chunk record.
        offset: u64,
        /// The chunk's compression.
        compression: &'static str,
        /// The decompressor's complaint.
        what: String,
    },
    /// A message's bytes do not decode as the type asked for.
    #[error("message on {topic} at time {time} (bag type {msg_type}) does not decode as {wanted}: {source}")]
    Decode {
        /// The message's topic.
        topic: String,
        /// The message's receive time in the bag.
        time: Stamp,
        /// The type the bag's connection declares.
        msg_type: String,
        /// The Rust type decoding was attempted with.
        wanted: &'static str,
        /// The decoder's error.
        source: io::Error,
    },
    /// A message could not be serialised (writer side).
    #[error("{}: cannot serialise a {msg_type} for {topic}: {source}", path.display())]
    Encode {
        /// The bag being written.
        path: PathBuf,
        /// The connection's topic.
        topic: String,
        /// The connection's type.
        msg_type: String,
        /// The encoder's error.
        source: io::Error,
    },
    /// A writer call got something it cannot store: an unknown connection id, a time before the epoch or past
    /// 2106, a malformed MD5, a record longer than 4 GiB.
    #[error("{}: {what}", path.display())]
    InvalidInput {
        /// The bag being written.
        path: PathBuf,
        /// What was wrong.
        what: String,
    },
}
