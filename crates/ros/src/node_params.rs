//! The parameters of each node that are not the pipeline's (`config/irat.yaml`): one struct per node, its
//! defaults in its `Default`, read from the node's private namespace with [`params::get_or`](crate::params::get_or)
//! and checked by `validate`, whose errors name the key and its bound.
use crate::params::{get_or, ParamError};
use std::time::Duration;

/// A value out of range: the error names the key and its bound.
fn invalid(key: &str, value: impl std::fmt::Display, bound: &str) -> ParamError {
    ParamError::Invalid { key: key.into(), message: format!("{value} must be {bound}") }
}

/// `Err` naming `key` unless `value` is finite and `> 0`.
fn positive(key: &str, value: f64) -> Result<(), ParamError> {
    if value.is_finite() && value > 0.0 {
        Ok(())
    } else {
        Err(invalid(key, value, "finite and > 0"))
    }
}

/// `Err` naming `key` unless `value` is finite and `≥ 0`.
fn non_negative(key: &str, value: f64) -> Result<(), ParamError> {
    if value.is_finite() && value >= 0.0 {
        Ok(())
    } else {
        Err(invalid(key, value, "finite and ≥ 0"))
    }
}

/// `~map_file` as an optional path (empty = none).
fn map_file(value: &str) -> Option<std::path::PathBuf> {
    (!value.is_empty()).then(|| std::path::PathBuf::from(value))
}

/// The `attractor` node's own parameters.
#[derive(Debug, Clone, PartialEq)]
pub struct AttractorNode {
    /// `~idle_flush`: seconds without input after which the stage is flushed, so a missing experience map
    /// never holds it back (default: 2).
    pub idle_flush_s: f64,
    /// `~activity_period`: seconds between the activity images of ring and torus; 0 = never (default: 0.2).
    pub activity_period_s: f64,
    /// `~map_file`: the experience map's file; the attractor keeps `<map_file>.attractor` beside it
    /// (default: empty = nothing saved).
    pub map_file: String,
    /// `~save_period`: seconds between saves of the state while it changes (default: 1).
    pub save_period_s: f64,
}

impl Default for AttractorNode {
    fn default() -> Self {
        AttractorNode { idle_flush_s: 2.0, activity_period_s: 0.2, map_file: String::new(), save_period_s: 1.0 }
    }
}

impl AttractorNode {
    /// Reads and checks every key; a key that is not set keeps its default.
    ///
    /// # Errors
    /// A [`ParamError`] naming the key.
    pub fn read() -> Result<Self, ParamError> {
        let d = Self::default();
        let p = AttractorNode {
            idle_flush_s: get_or("~idle_flush", d.idle_flush_s)?,
            activity_period_s: get_or("~activity_period", d.activity_period_s)?,
            map_file: get_or("~map_file", d.map_file)?,
            save_period_s: get_or("~save_period", d.save_period_s)?,
        };
        p.validate()?;
        Ok(p)
    }

    /// # Errors
    /// [`ParamError::Invalid`] naming the first key out of range and its bound.
    pub fn validate(&self) -> Result<(), ParamError> {
        positive("~idle_flush", self.idle_flush_s)?;
        non_negative("~activity_period", self.activity_period_s)?;
        positive("~save_period", self.save_period_s)
    }

    /// `~idle_flush` as a duration.
    pub fn idle_flush(&self) -> Duration {
        Duration::from_secs_f64(self.idle_flush_s)
    }

    /// `~save_period` as a duration.
    pub fn save_period(&self) -> Duration {
        Duration::from_secs_f64(self.save_period_s)
    }

    /// `~map_file`, `None` when empty.
    pub fn map_file(&self) -> Option<std::path::PathBuf> {
        map_file(&self.map_file)
    }
}

/// The `experience_map` node's own parameters.
#[derive(Debug, Clone, PartialEq)]
pub struct MapNode {
    /// `~map_file`: loaded at start if it exists, saved while it changes and at shutdown (default: empty =
    /// none).
    pub map_file: String,
    /// `~idle_flush`: seconds without input after which the buffered odometry is integrated; longer than
    /// the attractor's, whose last actions come only after its own flush (default: 5).
    pub idle_flush_s: f64,
    /// `~publish_period`: seconds between publications of the map, markers, pose and path while the map
    /// changes (default: 0.5).
    pub publish_period_s: f64,
    /// `~save_period`: seconds between saves of `~map_file` while the map changes (default: 1).
    pub save_period_s: f64,
    /// `~sync_wait`: seconds a restarted map waits for an attractor to answer its sync before it goes on
    /// without one (default: 2).
    pub sync_wait_s: f64,
}

impl Default for MapNode {
    fn default() -> Self {
        MapNode {
            map_file: String::new(),
            idle_flush_s: 5.0,
            publish_period_s: 0.5,
            save_period_s: 1.0,
            sync_wait_s: 2.0,
        }
    }
}

impl MapNode {
    /// Reads and checks every key; a key that is not set keeps its default.
    ///
    /// # Errors
    /// A [`ParamError`] naming the key.
    pub fn read() -> Result<Self, ParamError> {
        let d = Self::default();
        let p = MapNode {
            map_file: get_or("~map_file", d.map_file)?,
            idle_flush_s: get_or("~idle_flush", d.idle_flush_s)?,
            publish_period_s: get_or("~publish_period", d.publish_period_s)?,
            save_period_s: get_or("~save_period", d.save_period_s)?,
            sync_wait_s: get_or("~sync_wait", d.sync_wait_s)?,
        };
        p.validate()?;
        Ok(p)
    }

    /// # Errors
    /// [`ParamError::Invalid`] naming the first key out of range and its bound.
    pub fn validate(&self) -> Result<(), ParamError> {
        positive("~idle_flush", self.idle_flush_s)?;
        positive("~publish_period", self.publish_period_s)?;
        positive("~save_period", self.save_period_s)?;
        non_negative("~sync_wait", self.sync_wait_s)
    }

    /// `~map_file`, `None` when empty.
    pub fn map_file(&self) -> Option<std::path::PathBuf> {
        map_file(&self.map_file)
    }
}

/// The `local_view` node's own parameters.
#[derive(Debug, Clone, PartialEq)]
pub struct LocalViewNode {
    /// `~image_transport`: `compressed` (`<root>/camera/image/compressed`) or `raw` (`<root>/camera/image`)
    /// (default: `compressed`).
    pub image_transport: String,
    /// `~image_every`: publish the view beside its matched template every this many images; 0 = never
    /// (default: 10).
    pub image_every: u64,
    /// `~map_file`: the experience map's file; the local view keeps `<map_file>.templates` beside it
    /// (default: empty = nothing saved).
    pub map_file: String,
}

impl Default for LocalViewNode {
    fn default() -> Self {
        LocalViewNode { image_transport: "compressed".into(), image_every: 10, map_file: String::new() }
    }
}

impl LocalViewNode {
    /// Reads and checks every key; a key that is not set keeps its default.
    ///
    /// # Errors
    /// A [`ParamError`] naming the key.
    pub fn read() -> Result<Self, ParamError> {
        let d = Self::default();
        let p = LocalViewNode {
            image_transport: get_or("~image_transport", d.image_transport)?,
            image_every: get_or("~image_every", d.image_every)?,
            map_file: get_or("~map_file", d.map_file)?,
        };
        p.validate()?;
        Ok(p)
    }

    /// # Errors
    /// [`ParamError::Invalid`] naming `~image_transport` when it is neither `compressed` nor `raw`.
    pub fn validate(&self) -> Result<(), ParamError> {
        match self.image_transport.as_str() {
            "compressed" | "raw" => Ok(()),
            other => Err(invalid("~image_transport", format!("{other:?}"), "compressed or raw")),
        }
    }

    /// `true` for `~image_transport: raw`.
    pub fn raw(&self) -> bool {
        self.image_transport == "raw"
    }

    /// `~map_file`, `None` when empty.
    pub fn map_file(&self) -> Option<std::path::PathBuf> {
        map_file(&self.map_file)
    }
}

/// The `replayer` node's parameters.
#[derive(Debug, Clone, PartialEq)]
pub struct ReplayerNode {
    /// `~bag`: the bag to play (required).
    pub bag: String,
    /// `~rate`: 1 = real time, 10 = ten times, 0 = as fast as the pipeline keeps up (default: 1).
    pub rate: f64,
    /// `~start`: seconds from the bag's first message to start at (default: 0).
    pub start_s: f64,
    /// `~duration`: seconds to play; 0 = to the end (default: 0).
    pub duration_s: f64,
    /// `~loop`: replay again at the end; stamps then repeat, so only for viewing (default: false).
    pub repeat: bool,
    /// `~window`: at rate 0, images in flight until their `LocalView/Template` arrives, ≥ 1 (default: 8).
    pub window: usize,
    /// `~wait_timeout`: seconds to wait for the pipeline's subscribers before the first message; 0 =
    /// forever; then it plays anyway, with a warning (default: 30).
    pub wait_timeout_s: f64,
    /// `~wait_for_nodes`: also wait until each of these nodes (names, separated by spaces or commas; a
    /// name without a leading `/` is global) subscribes to `/clock`, as every node with `use_sim_time`
    /// does: a test node that watches the replay, so that it sees the whole bag however loaded the
    /// machine (default: empty). A subscriber *count* cannot say this: the pipeline's nodes and the
    /// replayer itself subscribe to `/clock` too.
    pub wait_for_nodes: Vec<String>,
}

impl Default for ReplayerNode {
    fn default() -> Self {
        ReplayerNode {
            bag: String::new(),
            rate: 1.0,
            start_s: 0.0,
            duration_s: 0.0,
            repeat: false,
            window: 8,
            wait_timeout_s: 30.0,
            wait_for_nodes: Vec::new(),
        }
    }
}

impl ReplayerNode {
    /// Reads and checks every key; a key that is not set keeps its default.
    ///
    /// # Errors
    /// A [`ParamError`] naming the key.
    pub fn read() -> Result<Self, ParamError> {
        let d = Self::default();
        let p = ReplayerNode {
            bag: get_or("~bag", d.bag)?,
            rate: get_or("~rate", d.rate)?,
            start_s: get_or("~start", d.start_s)?,
            duration_s: get_or("~duration", d.duration_s)?,
            repeat: get_or("~loop", d.repeat)?,
            window: get_or("~window", d.window)?,
            wait_timeout_s: get_or("~wait_timeout", d.wait_timeout_s)?,
            wait_for_nodes: node_names(&get_or("~wait_for_nodes", String::new())?),
        };
        p.validate()?;
        Ok(p)
    }

    /// # Errors
    /// [`ParamError::Invalid`] naming the first key that is missing or out of range, and its bound.
    pub fn validate(&self) -> Result<(), ParamError> {
        if self.bag.is_empty() {
            return Err(ParamError::Invalid {
                key: "~bag".into(),
                message: "not set (e.g. `rosrun cogmap replayer _bag:=/path/to.bag`)".into(),
            });
        }
        non_negative("~rate", self.rate)?;
        non_negative("~start", self.start_s)?;
        non_negative("~duration", self.duration_s)?;
        non_negative("~wait_timeout", self.wait_timeout_s)?;
        if self.window == 0 {
            return Err(invalid("~window", self.window, "≥ 1"));
        }
        Ok(())
    }
}

/// The node names of `~wait_for_nodes`: split at spaces and commas, each made global (`/name`).
pub fn node_names(list: &str) -> Vec<String> {
    (list.split([' ', ',']).filter(|n| !n.is_empty()))
        .map(|n| if n.starts_with('/') { n.to_string() } else { format!("/{n}") })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_defaults_are_valid_except_the_replayers_required_bag() {
        assert!(AttractorNode::default().validate().is_ok());
        assert!(MapNode::default().validate().is_ok());
        assert!(LocalViewNode::default().validate().is_ok());
        let e = ReplayerNode::default().validate().unwrap_err().to_string();
        assert!(e.starts_with("parameter `~bag`: not set"), "{e}");
        assert!(ReplayerNode { bag: "x.bag".into(), ..ReplayerNode::default() }.validate().is_ok());
    }

    #[test]
    fn wait_for_nodes_splits_at_spaces_and_commas_and_makes_names_global() {
        assert_eq!(node_names("e2e_check"), ["/e2e_check"]);
        assert_eq!(node_names(" /a,b  ns/c ,"), ["/a", "/b", "/ns/c"]);
        assert!(node_names("").is_empty() && node_names(" , ").is_empty());
    }

    #[test]
    fn a_value_out_of_range_names_the_key_and_its_bound() {
        let e = AttractorNode { idle_flush_s: 0.0, ..AttractorNode::default() }.validate().unwrap_err();
        assert_eq!(e.to_string(), "parameter `~idle_flush`: 0 must be finite and > 0");
        let e = AttractorNode { activity_period_s: -1.0, ..AttractorNode::default() }.validate().unwrap_err();
        assert_eq!(e.to_string(), "parameter `~activity_period`: -1 must be finite and ≥ 0");
        let e = MapNode { publish_period_s: f64::NAN, ..MapNode::default() }.validate().unwrap_err();
        assert!(e.to_string().contains("~publish_period"), "{e}");
        let e = LocalViewNode { image_transport: "theora".into(), ..LocalViewNode::default() }.validate().unwrap_err();
        assert_eq!(e.to_string(), "parameter `~image_transport`: \"theora\" must be compressed or raw");
        let bag = || ReplayerNode { bag: "x.bag".into(), ..ReplayerNode::default() };
        let e = ReplayerNode { window: 0, ..bag() }.validate().unwrap_err();
        assert_eq!(e.to_string(), "parameter `~window`: 0 must be ≥ 1");
        let e = ReplayerNode { rate: -2.0, ..bag() }.validate().unwrap_err();
        assert!(e.to_string().contains("~rate"), "{e}");
    }

    #[test]
    fn an_empty_map_file_is_none() {
        assert_eq!(AttractorNode::default().map_file(), None);
        let p = MapNode { map_file: "/tmp/m.json".into(), ..MapNode::default() };
        assert_eq!(p.map_file(), Some(std::path::PathBuf::from("/tmp/m.json")));
        assert!(LocalViewNode { image_transport: "raw".into(), ..LocalViewNode::default() }.raw());
    }
}
