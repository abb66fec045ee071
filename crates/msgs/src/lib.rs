//! # cogmap-msgs
//!
//! The ROS 1 messages cogmap's bags and nodes carry, as plain Rust structs with their ROS 1 serialisation,
//! MD5 sums and full definitions, plus [`convert`]: the one place where a message becomes a `cogmap-core`
//! value and back. No ROS client library is involved: the structs are generated at build time (`build.rs`)
//! from the repository's `.msg` files — the package's own `msg/` (package `cogmap`) and the standard
//! definitions vendored verbatim from Debian's ROS packages in `crates/msgs/ros/<pkg>/msg/` (BSD licence in
//! `crates/msgs/ros/LICENSE`). The ROS nodes (`cogmap-ros`) publish these same types through rosrust.
//!
//! Field names and Rust types are rosrust's (`type` becomes `type_`; `T[]` is `Vec<T>`, `T[N]` is
//! `[T; N]`); constants are associated constants (`visualization_msgs::Marker::SPHERE_LIST`).
//! `cogmap::ViewTemplate` and `cogmap::TopologicalAction` have exactly OpenRatSLAM's fields, so their MD5
//! sums equal `ratslam_ros`'s and either system's tools read the other's bags.
//!
//! ```
//! use cogmap_msgs::{nav_msgs::Odometry, RosMessage};
//! let mut m = Odometry::default();
//! m.twist.twist.linear.x = 0.25;
//! let bytes = m.encode();
//! assert_eq!(Odometry::decode(&bytes).unwrap(), m);
//! assert_eq!(Odometry::MD5, "cd5e73d190d741a2f92e81eda573aca7");
//! ```
#![allow(clippy::all, clippy::pedantic)]

pub mod convert;
pub mod topics;
pub mod wire;

include!(concat!(env!("OUT_DIR"), "/messages.rs"));

/// ROS `time`: seconds and nanoseconds since the epoch.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub struct Time {
    /// Whole seconds.
    pub sec: u32,
    /// Nanoseconds, `0 .. 1e9`.
    pub nsec: u32,
}

impl Time {
    /// Nanoseconds since the epoch.
    pub fn nanos(self) -> i64 {
        i64::from(self.sec) * 1_000_000_000 + i64::from(self.nsec)
    }
}

/// ROS `duration`: signed seconds and nanoseconds.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub struct Duration {
    /// Whole seconds.
    pub sec: i32,
    /// Nanoseconds.
    pub nsec: i32,
}

/// Bytes that do not decode as the message type asked for.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct DecodeError(pub String);

impl std::fmt::Display for DecodeError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for DecodeError {}

/// A ROS 1 message type: its serialisation and the facts a bag connection or a ROS topic carries.
pub trait RosMessage: wire::Wire + Clone + std::fmt::Debug + Default + PartialEq + Send + Sync + 'static {
    /// `package/Name`.
    const TYPE: &'static str;
    /// The MD5 sum ROS computes from the definition (`rosmsg md5`).
    const MD5: &'static str;
    /// The full definition with every dependency (a bag connection's `message_definition`).
    const DEFINITION: &'static str;

    /// The top-level `std_msgs/Header header`, if the type has one.
    fn header_mut(&mut self) -> Option<&mut std_msgs::Header> {
        None
    }

    /// The message serialised (no length prefix, as in a bag's message data record).
    fn encode(&self) -> Vec<u8> {
        let mut w = Vec::new();
        self.write(&mut w);
        w
    }

    /// Decodes one message that must fill `bytes` exactly.
    ///
    /// # Errors
    /// [`DecodeError`] naming the type if the data ends early, is invalid or has bytes left over.
    fn decode(bytes: &[u8]) -> Result<Self, DecodeError> {
        let mut r = wire::Reader::new(bytes);
        let m = Self::read(&mut r).map_err(|e| DecodeError(format!("{}: {e}", Self::TYPE)))?;
        match r.remaining() {
            0 => Ok(m),
            n => Err(DecodeError(format!(
                "{}: {n} of {} bytes left over after the message (another type or MD5?)",
                Self::TYPE,
                bytes.len()
            ))),
        }
    }
}

#[cfg(test)]
mod tests;
