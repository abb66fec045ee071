//! The wiring every node shares: starting up against a master, subscriptions that only forward
//! into one channel, and wait loops that stop on shutdown.
//!
//! rosrust runs each subscription's callback on its own thread. A cogmap node therefore never
//! computes in a callback: [`forward`] sends the message (wrapped in the node's input enum) into
//! one `mpsc` channel, and the node's single algorithm thread receives from it. A send on a
//! closed channel (the algorithm thread has finished during shutdown) is ignored, not unwrapped.
//!
//! Nodes publish and subscribe the plain `cogmap-msgs` structs: [`Ros`] gives any of them rosrust's
//! `Message` through the crate's own serialisation, type name, MD5 sum and definition, so rosrust generates
//! no message types and every definition has one source (`msg/` and `crates/msgs/ros/`).
use cogmap_msgs::RosMessage;
use std::io;
use std::sync::atomic::{AtomicU64, AtomicUsize, Ordering};
use std::sync::mpsc::Sender;
use std::sync::Arc;
use std::time::{Duration, Instant};

/// A `cogmap-msgs` message as rosrust sees it. [`publisher`], [`send`] and [`forward`] wrap and unwrap it.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Ros<M>(pub M);

impl<M: RosMessage> rosrust::RosMsg for Ros<M> {
    fn encode<W: io::Write>(&self, mut w: W) -> io::Result<()> {
        w.write_all(&self.0.encode())
    }
    /// rosrust hands the subscriber a reader over exactly one message.
    fn decode<R: io::Read>(mut r: R) -> io::Result<Self> {
        let mut bytes = Vec::new();
        r.read_to_end(&mut bytes)?;
        M::decode(&bytes).map(Ros).map_err(|e| io::Error::new(io::ErrorKind::InvalidData, e))
    }
}

impl<M: RosMessage> rosrust::Message for Ros<M> {
    fn msg_definition() -> String {
        M::DEFINITION.into()
    }
    fn md5sum() -> String {
        M::MD5.into()
    }
    fn msg_type() -> String {
        M::TYPE.into()
    }
    /// As rosrust's generated types: a zero `header.seq` is numbered, a zero stamp becomes now.
    fn set_header(&mut self, clock: &std::sync::Arc<dyn rosrust::Clock>, seq: &std::sync::Arc<AtomicUsize>) {
        if let Some(h) = self.0.header_mut() {
            if h.seq == 0 {
                h.seq = seq.fetch_add(1, Ordering::SeqCst) as u32;
            }
            if h.stamp.sec == 0 && h.stamp.nsec == 0 {
                let now = clock.now();
                h.stamp = cogmap_msgs::Time { sec: now.sec, nsec: now.nsec };
            }
        }
    }
}

/// A publisher of one `cogmap-msgs` type.
pub type Publisher<T> = rosrust::Publisher<Ros<T>>;

/// Connects to the master as node `name`, waiting for it instead of panicking as `rosrust::init`
/// does (roslaunch starts nodes alongside the master; `rosrun` may be started first).
///
/// A command-line parameter that cannot be read (`_rate:=[`, a bad name) is not a master that is
/// starting up: it is reported and the process exits with status 2 instead of waiting forever.
pub fn init(name: &str) {
    use rosrust::error::ErrorKind;
    let mut warned = false;
    while let Err(e) = rosrust::try_init(name) {
        if matches!(e.kind(), ErrorKind::BadYamlData(_) | ErrorKind::CannotResolveName(_) | ErrorKind::Naming(_)) {
            eprintln!("{name}: bad command-line argument: {e}");
            std::process::exit(2);
        }
        if !warned {
            eprintln!(
                "{name}: no ROS master at {} ({e}); waiting for it (start roscore)",
                std::env::var("ROS_MASTER_URI").unwrap_or_else(|_| "http://localhost:11311".into())
            );
            warned = true;
        }
        std::thread::sleep(Duration::from_millis(500));
    }
}

/// A subscription that forwards every message into the node's channel, counting them.
pub struct Input {
    topic: String,
    received: Arc<AtomicU64>,
    _subscriber: rosrust::Subscriber,
}

impl std::fmt::Debug for Input {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Input").field("topic", &self.topic).field("received", &self.received()).finish()
    }
}

impl Input {
    /// The resolved topic name.
    pub fn topic(&self) -> &str {
        &self.topic
    }
    /// Messages received so far.
    pub fn received(&self) -> u64 {
        self.received.load(Ordering::Relaxed)
    }
    /// Publishers connected to this subscription.
    pub fn publisher_count(&self) -> usize {
        self._subscriber.publisher_count()
    }
}

/// Subscribes to `topic` with an unbounded queue ([`crate::topics::INPUT_QUEUE`]); the callback
/// only wraps the message with `wrap` and sends it into `tx`.
///
/// # Errors
/// rosrust's error (bad name, master unreachable), with the topic.
pub fn forward<T, E, F>(topic: &str, tx: &Sender<E>, wrap: F) -> anyhow::Result<Input>
where
    T: RosMessage,
    E: Send + 'static,
    F: Fn(T) -> E + Send + Sync + 'static,
{
    let received = Arc::new(AtomicU64::new(0));
    let (count, tx) = (Arc::clone(&received), tx.clone());
    let sub = rosrust::subscribe(topic, crate::topics::INPUT_QUEUE, move |Ros(m): Ros<T>| {
        count.fetch_add(1, Ordering::Relaxed);
        let _ = tx.send(wrap(m)); // closed = shutting down: nothing left to do with it
    })
    .map_err(|e| anyhow::anyhow!("cannot subscribe to {topic}: {e}"))?;
    Ok(Input { topic: topic.to_string(), received, _subscriber: sub })
}

/// Advertises `topic` with an unbounded queue ([`crate::topics::OUTPUT_QUEUE`]).
///
/// # Errors
/// rosrust's error, with the topic.
pub fn publisher<T: RosMessage>(topic: &str) -> anyhow::Result<Publisher<T>> {
    rosrust::publish(topic, crate::topics::OUTPUT_QUEUE).map_err(|e| anyhow::anyhow!("cannot advertise {topic}: {e}"))
}

/// Publishes `msg`, logging (not panicking on) a failure; returns whether it was sent. A header
/// stamp of zero is filled in with `now` by rosrust; every cogmap message carries its data stamp.
pub fn send<T: RosMessage>(publisher: &Publisher<T>, topic: &str, msg: T) -> bool {
    send_ros(publisher, topic, Ros(msg))
}

/// [`send`] for any rosrust message (the replayer's `RawMessage`).
pub fn send_ros<T: rosrust::Message>(publisher: &rosrust::Publisher<T>, topic: &str, msg: T) -> bool {
    match publisher.send(msg) {
        Ok(()) => true,
        Err(e) => {
            rosrust::ros_warn!("publishing on {topic} failed: {e}");
            false
        }
    }
}

/// Polls `done` every 10 ms until it is true (`Some(true)`), `timeout` passes (`Some(false)`) or
/// the node is shut down (`None`).
pub fn wait_until(timeout: Duration, mut done: impl FnMut() -> bool) -> Option<bool> {
    let start = Instant::now();
    loop {
        if done() {
            return Some(true);
        }
        if !rosrust::is_ok() {
            return None;
        }
        if start.elapsed() >= timeout {
            return Some(false);
        }
        std::thread::sleep(Duration::from_millis(10));
    }
}

/// A node's `main`: runs `run`, logs its error through rosout (with the whole cause chain) and turns the
/// result into the process exit code, so no node panics on an error.
pub fn main(run: impl FnOnce() -> anyhow::Result<()>) -> std::process::ExitCode {
    match run() {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            rosrust::ros_err!("{e:#}");
            std::process::ExitCode::FAILURE
        }
    }
}
