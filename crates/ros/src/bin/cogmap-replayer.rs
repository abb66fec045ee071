//! `replayer`: plays a bag into the pipeline with the original bytes and header stamps.
//!
//! Every topic of the bag is republished under its own name with the bag's type, MD5 and
//! definition (raw bytes, never re-encoded), plus `/clock` (bag time, at most every 10 ms of bag and of wall
//! time: [`ClockTicks`]).
//! Parameters: `~bag` (required), `~rate` (1 = real time, 10 = ten times, 0 = as fast as the pipeline
//! keeps up: at most `~window` images (default 8) in flight until their `LocalView/Template`
//! arrives), `~start` / `~duration` (s from the bag's first message; duration 0 = to the end),
//! `~loop` (replay again; stamps then repeat, so only for viewing), `~wait_timeout` (s to wait
//! before the first message for the pipeline's subscribers: one on the image topic, two on odometry
//! (attractor and experience map); default 30, 0 = forever; then it plays anyway, with a warning),
//! `~wait_for_nodes` (also wait until these nodes, names separated by spaces or commas, subscribe to
//! `/clock`: a test node watching the replay; default none). At the end of the bag it waits until the
//! local view has answered every image it sent (at most 10 s without an answer), so that the last
//! images are not lost with the process. A missing or empty bag, or a bag without an image topic, is
//! an error (exit 1).
use anyhow::{bail, Context};
use cogmap_bag::BagReader;
use cogmap_core::Stamp;
use cogmap_msgs::{cogmap, convert, rosgraph_msgs::Clock};
use cogmap_ros::node_params::ReplayerNode;
use cogmap_ros::replay::{header_stamp, progress_line, ClockTicks, Pace, Slice};
use cogmap_ros::{node, topics};
use rosrust::{RawMessage, RawMessageDescription};
use std::collections::{BTreeMap, HashMap, VecDeque};
use std::sync::mpsc;
use std::time::{Duration, Instant};

const IMAGE_TYPES: [&str; 2] = ["sensor_msgs/CompressedImage", "sensor_msgs/Image"];

fn run() -> anyhow::Result<()> {
    node::init("replayer");
    let topics = cogmap_ros::topics::from_param()?;
    let p = ReplayerNode::read()?;
    let mut player = Player::open(&p, &topics)?;
    if !player.wait_for_pipeline(p.wait_timeout_s, &p.wait_for_nodes, &topics) {
        return Ok(()); // shut down while waiting
    }
    while player.play_once()? && p.repeat && rosrust::is_ok() {}
    for (topic, n) in &player.counts {
        rosrust::ros_info!("published {n:8} on {topic}");
    }
    Ok(())
}

/// The bag, a raw publisher per topic, `/clock`, and the templates that answer images in flight.
struct Player {
    path: String,
    bag: BagReader,
    image_topics: Vec<String>,
    pubs: HashMap<String, rosrust::Publisher<RawMessage>>,
    clock: node::Publisher<Clock>,
    acks: mpsc::Receiver<Stamp>,
    ack: node::Input,
    pace: Pace,
    window: usize,
    slice: Slice,
    counts: BTreeMap<String, u64>,
}

impl Player {
    /// Opens `~bag` and advertises every topic of it, with the bag's type, MD5 and definition.
    fn open(p: &ReplayerNode, topics: &topics::Topics) -> anyhow::Result<Self> {
        let path = p.bag.clone();
        let bag = BagReader::open(&path).with_context(|| format!("cannot open bag {path}"))?;
        let info = bag.info();
        if info.messages == 0 {
            bail!("bag {path} holds no messages");
        }
        let image_topics: Vec<String> = (info.topics.iter())
            .filter(|t| IMAGE_TYPES.contains(&t.msg_type.as_str()))
            .map(|t| t.topic.clone())
            .collect();
        if image_topics.is_empty() {
            let all: Vec<String> = info.topics.iter().map(|t| format!("{} ({})", t.topic, t.msg_type)).collect();
            bail!("bag {path} has no image topic (sensor_msgs/CompressedImage or Image), only {}", all.join(", "));
        }
        let mut pubs: HashMap<String, rosrust::Publisher<RawMessage>> = HashMap::new();
        for c in bag.connections() {
            if !pubs.contains_key(&c.topic) {
                let desc = RawMessageDescription {
                    msg_definition: c.definition.clone(),
                    md5sum: c.md5sum.clone(),
                    msg_type: c.msg_type.clone(),
                };
                let p = rosrust::publish_with_description(&c.topic, topics::OUTPUT_QUEUE, desc)
                    .map_err(|e| anyhow::anyhow!("cannot advertise {}: {e}", c.topic))?;
                pubs.insert(c.topic.clone(), p);
            }
        }
        let (ack_tx, acks) = mpsc::channel();
        let ack = node::forward(&topics.template(), &ack_tx, |m: cogmap::ViewTemplate| {
            convert::stamp_from_ros(m.header.stamp)
        })?;
        let slice = Slice::new(info.start, info.end, p.start_s, p.duration_s);
        Ok(Player {
            clock: node::publisher::<Clock>(topics::CLOCK)?,
            path,
            bag,
            image_topics,
            pubs,
            acks,
            ack,
            pace: Pace::new(p.rate),
            window: p.window,
            slice,
            counts: BTreeMap::new(),
        })
    }

    /// Waits for the pipeline's subscribers (one on the image topic, two on odometry) and for the
    /// `nodes` on `/clock`, so that the first messages are not lost, at most `wait_timeout` s (0 =
    /// forever). `false` on shutdown.
    fn wait_for_pipeline(&self, wait_timeout: f64, nodes: &[String], topics: &topics::Topics) -> bool {
        let wait = BTreeMap::from([(self.image_topics[0].clone(), 1), (format!("/{}", topics.odom()), 2)]);
        let timeout = if wait_timeout > 0.0 { Duration::from_secs_f64(wait_timeout) } else { Duration::MAX };
        let info = self.bag.info();
        rosrust::ros_info!(
            "{}: {:.1} s, {} messages; waiting for subscribers {wait:?} and nodes {nodes:?} on /clock",
            self.path,
            info.duration_secs(),
            info.messages
        );
        let pubs = &self.pubs;
        let clock = &self.clock;
        let connected = || {
            let on_clock = clock.subscriber_names();
            nodes.iter().all(|n| on_clock.contains(n))
                && wait.iter().all(|(t, &n)| pubs.get(t.as_str()).is_none_or(|p| p.subscriber_count() >= n))
        };
        match node::wait_until(timeout, connected) {
            None => return false,
            Some(false) => {
                rosrust::ros_warn!("subscribers not all connected after {wait_timeout} s; playing anyway");
            }
            Some(true) => {}
        }
        // Connected is not yet ready: give the pipeline's own links (attractor → experience map) time.
        node::wait_until(Duration::from_secs(1), || false).is_some()
    }

    /// Plays the slice once. `false` when the node shut down.
    fn play_once(&mut self) -> anyhow::Result<bool> {
        let info = self.bag.info();
        let total_s = self.slice.until.unwrap_or(info.end).seconds_since(self.slice.from).max(0.0);
        let (wall0, mut first, mut ticks) = (Instant::now(), None, ClockTicks::default());
        let (mut in_flight, mut sent, mut last_log) = (VecDeque::new(), 0u64, Instant::now());
        for m in self.bag.messages(&[]) {
            let m = m.with_context(|| format!("reading {}", self.path))?;
            if !self.slice.contains(m.time) {
                if self.slice.until.is_some_and(|u| m.time >= u) {
                    break;
                }
                continue;
            }
            let image = self.image_topics.iter().any(|t| *t == *m.topic);
            let t0 = *first.get_or_insert(m.time);
            if !self.wait_until_due(wall0, t0, m.time, image, &mut in_flight) || !rosrust::is_ok() {
                return Ok(false);
            }
            if ticks.due(m.time, Instant::now()) {
                node::send(&self.clock, topics::CLOCK, Clock { clock: convert::stamp_to_ros(m.time) });
            }
            let stamp = image.then(|| header_stamp(&m.data).unwrap_or(m.time));
            if let Some(p) = self.pubs.get(&*m.topic) {
                if node::send_ros(p, &m.topic, RawMessage(m.data)) {
                    in_flight.extend(stamp);
                    *self.counts.entry(m.topic.to_string()).or_default() += 1;
                    sent += 1;
                }
            }
            if last_log.elapsed() >= Duration::from_secs(5) {
                last_log = Instant::now();
                let played = m.time.seconds_since(self.slice.from);
                rosrust::ros_info!("{}", progress_line(played, total_s, wall0.elapsed().as_secs_f64(), sent));
            }
        }
        rosrust::ros_info!("{}", progress_line(total_s, total_s, wall0.elapsed().as_secs_f64(), sent));
        Ok(self.wait_for_answers(&mut in_flight))
    }

    /// At the end of the bag: waits until the local view has answered every image in flight, so that
    /// none is still queued in a publisher when the process ends (at most 10 s without an answer, then
    /// a warning), then lets the publishers' threads write what follows the last image. `false` on
    /// shutdown.
    fn wait_for_answers(&self, in_flight: &mut VecDeque<Stamp>) -> bool {
        if self.ack.publisher_count() > 0 {
            match wait_for_room(&self.acks, in_flight, 1, Duration::from_secs(10)) {
                None => return false,
                Some(false) => {
                    let n = in_flight.len();
                    rosrust::ros_warn!("{n} images sent were not answered by a LocalView/Template within 10 s");
                }
                Some(true) => {}
            }
        }
        in_flight.clear();
        node::wait_until(Duration::from_millis(500), || false).is_some()
    }

    /// Waits until the message of bag time `t` is due: its wall deadline at a rate, or at rate 0 (for
    /// an `image`, while a local view answers) room among the images in flight. `false` on shutdown.
    fn wait_until_due(
        &self,
        wall0: Instant,
        first: Stamp,
        t: Stamp,
        image: bool,
        in_flight: &mut VecDeque<Stamp>,
    ) -> bool {
        if let Some(due) = self.pace.due(first, t) {
            let deadline = wall0 + due;
            let left = deadline.saturating_duration_since(Instant::now());
            return node::wait_until(left, || Instant::now() >= deadline).is_some();
        }
        if image && self.ack.publisher_count() > 0 {
            // Rate 0: bound the images in flight; a template answers every image up to its stamp.
            match wait_for_room(&self.acks, in_flight, self.window, Duration::from_secs(10)) {
                None => return false,
                Some(false) => {
                    rosrust::ros_warn!("no LocalView/Template for 10 s; is local_view running? continuing");
                    in_flight.clear();
                }
                Some(true) => {}
            }
        }
        true
    }
}

/// Blocks until fewer than `window` images are in flight (`Some(true)`), `timeout` passes without
/// room (`Some(false)`) or the node shuts down (`None`). Each acknowledgement is a template stamp and
/// answers every image up to it. It waits on the channel itself, so an answer frees the slot at once.
fn wait_for_room(
    acks: &mpsc::Receiver<Stamp>,
    in_flight: &mut VecDeque<Stamp>,
    window: usize,
    timeout: Duration,
) -> Option<bool> {
    let deadline = Instant::now() + timeout;
    while in_flight.len() >= window {
        if !rosrust::is_ok() {
            return None;
        }
        let left = deadline.saturating_duration_since(Instant::now());
        if left.is_zero() {
            return Some(false);
        }
        match acks.recv_timeout(left.min(Duration::from_millis(100))) {
            Ok(s) => {
                while in_flight.front().is_some_and(|&f| f <= s) {
                    in_flight.pop_front();
                }
            }
            Err(mpsc::RecvTimeoutError::Timeout) => {}
            Err(mpsc::RecvTimeoutError::Disconnected) => return Some(false),
        }
    }
    Some(true)
}

fn main() -> std::process::ExitCode {
    node::main(run)
}
