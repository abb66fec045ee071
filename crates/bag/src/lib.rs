//! # cogmap-bag
//!
//! ROS 1 bag files (format 2.0) for cogmap: a writer that produces bags every ROS tool reads, and a reader that
//! returns the messages of chosen topics **in time order across all connections**, decoded into `cogmap-msgs` types.
//!
//! - [`BagWriter`]: chunked (none, bz2 or lz4 — the LZ4 *frame* format roslz4 reads), with connection records
//!   carrying type, MD5 and full message definition, index data records per chunk, chunk info records and the
//!   4096-byte file header, exactly like `rosbag record`. `rosbag info`, `rosbag check`, `rosbag play`, Python's
//!   `rosbag` module and the `rosbag` crate all read its bags.
//! - [`BagReader`]: opens a bag with the `rosbag` crate, reads its index (connections and chunk infos) and merges
//!   chunks k-way by time: a chunk is decompressed only when its start time reaches the head of the merge heap,
//!   so memory holds a few chunks, never the file. A bag whose index is missing or invalid (cut while recording,
//!   or damaged) is read by scanning its chunks with a bounds-checked parser of this crate: every message before
//!   the damage comes out, then one error naming the file, the offset and what was wrong.
//! - [`BagMessage::decode`]: typed decoding; a failure names topic, time and type.
//! - [`check`]: the analysis behind `cogmap bag check` (header-stamp order, gaps, rates, bag-time offsets).
//!
//! Bad input never panics: truncated files, bad magic or version, unknown compression, records running past
//! the end and undecodable messages are all [`BagError`]s.
//!
//! ```
//! use cogmap_bag::{BagReader, BagWriter, Compression, Stamp};
//! # fn main() -> Result<(), cogmap_bag::BagError> {
//! let dir = std::env::temp_dir().join(format!("cogmap-bag-doctest-{}", std::process::id()));
//! std::fs::create_dir_all(&dir).expect("temp dir");
//! let path = dir.join("demo.bag");
//! let mut w = BagWriter::create(&path, Compression::Lz4)?;
//! let c = w.add_raw_connection("/chatter", "std_msgs/String", "992ce8a1687cec8c8bd883ec73ca41d1", "string data\n")?;
//! for (i, t) in [3u32, 1, 2].into_iter().enumerate() {
//!     // A std_msgs/String is a u32 length and the bytes.
//!     let text = format!("hello {i}");
//!     let mut data = (text.len() as u32).to_le_bytes().to_vec();
//!     data.extend_from_slice(text.as_bytes());
//!     w.write_raw(c, Stamp::from_sec_nsec(t, 0), &data)?;
//! }
//! let summary = w.finish()?;
//! assert_eq!(summary.messages, 3);
//!
//! let bag = BagReader::open(&path)?;
//! assert_eq!(bag.connections()[0].msg_type, "std_msgs/String");
//! let times: Vec<i64> = bag.messages(&[]).map(|m| m.map(|m| m.time.nanos())).collect::<Result<_, _>>()?;
//! assert_eq!(times, [1_000_000_000, 2_000_000_000, 3_000_000_000]);   // time order, not write order
//! let info = bag.info();
//! assert_eq!(info.topics[0].count, 3);
//! # std::fs::remove_dir_all(&dir).ok();
//! # Ok(()) }
//! ```
#![deny(missing_docs)]

pub mod check;
mod error;
mod format;
mod info;
mod reader;
mod writer;

pub use cogmap_core::Stamp;
pub use error::BagError;
pub use info::{BagInfo, ChunkSummary, TopicInfo};
pub use reader::{BagReader, ConnectionInfo, Messages};
pub use writer::{BagSummary, BagWriter, ConnId, DEFAULT_CHUNK_THRESHOLD};

use std::fmt;
use std::sync::Arc;

/// How a chunk's records are compressed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Default)]
#[non_exhaustive]
pub enum Compression {
    /// Stored as is (`compression=none`).
    #[default]
    None,
    /// bzip2, level 9 like rosbag (`compression=bz2`).
    Bz2,
    /// An LZ4 frame as written by roslz4 (`compression=lz4`).
    Lz4,
}

impl Compression {
    /// The name in the chunk header and in `rosbag info`: `none`, `bz2` or `lz4`.
    pub fn as_str(self) -> &'static str {
        match self {
            Compression::None => "none",
            Compression::Bz2 => "bz2",
            Compression::Lz4 => "lz4",
        }
    }

    /// The compression named `name` in a chunk header, if known.
    pub fn from_name(name: &str) -> Option<Compression> {
        match name {
            "none" => Some(Compression::None),
            "bz2" => Some(Compression::Bz2),
            "lz4" => Some(Compression::Lz4),
            _ => None,
        }
    }
}

impl fmt::Display for Compression {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

impl std::str::FromStr for Compression {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        Compression::from_name(s).ok_or_else(|| format!("unknown compression {s:?} (expected none, bz2 or lz4)"))
    }
}

/// One message read from a bag: its connection's topic, type and MD5, its receive time and its serialised bytes.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct BagMessage {
    /// Topic of the connection.
    pub topic: Arc<str>,
    /// ROS type of the connection, e.g. `sensor_msgs/CompressedImage`.
    pub msg_type: Arc<str>,
    /// Receive (record) time stored with the message.
    pub time: Stamp,
    /// ROS serialisation of the message (no length prefix).
    pub data: Vec<u8>,
    /// MD5 sum of the connection's type (32 hex digits).
    pub md5sum: Arc<str>,
    /// Connection id in the bag.
    pub conn: u32,
}

impl BagMessage {
    /// Decodes the message as `T` (bag data has no length prefix). All bytes must be consumed.
    ///
    /// # Errors
    /// [`BagError::Decode`], naming topic, time and type, if the bytes run short, hold invalid UTF-8 where a
    /// string is expected, or leave bytes over.
    pub fn decode<T: cogmap_msgs::RosMessage>(&self) -> Result<T, BagError> {
        T::decode(&self.data).map_err(|e| BagError::Decode {
            topic: self.topic.to_string(),
            time: self.time,
            msg_type: self.msg_type.to_string(),
            wanted: std::any::type_name::<T>(),
            source: std::io::Error::new(std::io::ErrorKind::InvalidData, e),
        })
    }
}
