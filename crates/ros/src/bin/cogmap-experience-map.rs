//! `experience_map`: the experience map, optimised after every loop closure (Zeng et al. §2.2).
//!
//! Subscribes `<root>/odom` and `<root>/Attractor/TopologicalAction`; odometry and actions are
//! applied in header-stamp order by `MapStage`. Publishes `<root>/ExperienceMap/Correction` after
//! every CREATE_EDGE (the attractor waits for it), and every `~publish_period` s (default 0.5) when
//! the map changed: `ExperienceMap/Map` (cogmap/TopologicalMap, latched), `MapMarker` (latched),
//! `RobotPose`, `Path` and `/tf` `map → base_link`. `~map_file` (default empty = none): loaded at
//! start if it exists (a file that fails its checks stops the node and is left untouched), saved
//! atomically every `~save_period` s (default 1) while it changes and at shutdown; on start the map
//! re-synchronises with the attractor (`ExperienceMap/Sync`, `Attractor/Sync`, see
//! `cogmap_ros::restart`): it applies nothing until the attractor has answered, or `~sync_wait` s
//! (default 2) pass with no attractor, or twice `~idle_flush` with no answer. After `~idle_flush` s without input (default 5,
//! longer than the attractor's, whose last actions come only after its own flush) the buffered
//! odometry is integrated and the loop closures the map deferred are solved for (as the offline run does at its
//! end: `expmap.defer_tolerance`). Parameters of the map: the `~expmap` section of `config/irat.yaml`.
use anyhow::Context;
use cogmap_core::{MapCorrection, Stamp};
use cogmap_expmap::ExperienceMap;
use cogmap_msgs::{cogmap, convert, geometry_msgs, nav_msgs, std_msgs, tf2_msgs, visualization_msgs};
use cogmap_pipeline::MapStage;
use cogmap_ros::node_params::MapNode;
use cogmap_ros::schedule::{MapLoop, Release};
use cogmap_ros::{convert as ros_convert, node, params, topics, topics::Topics};
use std::sync::mpsc;
use std::time::{Duration, Instant};

// Each message is moved once through the channel; boxing the odometry would only add an allocation per message.
#[allow(clippy::large_enum_variant)]
enum In {
    Odom(nav_msgs::Odometry),
    Action(cogmap::TopologicalAction),
    Sync(std_msgs::Header),
}

struct Out {
    topics: Topics,
    correction: node::Publisher<cogmap::MapCorrection>,
    map: node::Publisher<cogmap::TopologicalMap>,
    markers: node::Publisher<visualization_msgs::MarkerArray>,
    pose: node::Publisher<geometry_msgs::PoseStamped>,
    path: node::Publisher<nav_msgs::Path>,
    tf: node::Publisher<tf2_msgs::TFMessage>,
    visited: Vec<u32>,
    last: Stamp,
    corrections: u64,
    dropped: u64,
}

impl Out {
    fn new(topics: &Topics, stage: &MapStage) -> anyhow::Result<Self> {
        Ok(Out {
            correction: node::publisher(&topics.correction())?,
            map: latched(&topics.map())?,
            markers: latched(&topics.map_marker())?,
            pose: node::publisher(&topics.robot_pose())?,
            path: node::publisher(&topics.path())?,
            tf: node::publisher(topics::TF)?,
            topics: topics.clone(),
            visited: stage.map().current_experience().into_iter().collect(),
            last: stage.map().experiences().last().map_or(Stamp::default(), |e| e.stamp),
            corrections: 0,
            dropped: 0,
        })
    }
    fn corrections(&mut self, cs: Vec<MapCorrection>) {
        for c in cs {
            if node::send(&self.correction, &self.topics.correction(), convert::correction_msg(&c)) {
                self.corrections += 1;
            }
        }
    }
    fn map(&self, m: &ExperienceMap) {
        let (t, pose) = (self.last, m.robot_pose());
        node::send(&self.map, &self.topics.map(), ros_convert::topological_map(t, m));
        node::send(&self.markers, &self.topics.map_marker(), ros_convert::map_markers(t, m));
        node::send(&self.pose, &self.topics.robot_pose(), ros_convert::robot_pose(t, &pose));
        node::send(&self.path, &self.topics.path(), ros_convert::path(t, m, &self.visited));
        node::send(&self.tf, topics::TF, ros_convert::map_to_base(t, &pose));
    }
}

fn latched<T: cogmap_msgs::RosMessage>(topic: &str) -> anyhow::Result<node::Publisher<T>> {
    let mut p = node::publisher(topic)?;
    p.set_latching(true);
    Ok(p)
}

fn run() -> anyhow::Result<()> {
    node::init("experience_map");
    let topics = cogmap_ros::topics::from_param()?;
    let node_params = MapNode::read()?;
    let map_file = node_params.map_file();
    let mut stage = MapStage::with_map(load(map_file.as_deref())?);
    stage.hold(); // until the attractor has sent again what this map missed (cogmap_ros::restart)
    stage.resync_on_gaps(true);
    let out = Out::new(&topics, &stage)?;
    let (tx, rx) = mpsc::channel();
    let inputs = [node::forward(&topics.odom(), &tx, In::Odom)?, node::forward(&topics.action(), &tx, In::Action)?];
    let answers = node::forward(&topics.attractor_sync(), &tx, In::Sync)?;
    drop(tx);
    let mut node = Node {
        sync: latched(&topics.map_sync())?,
        timing: MapLoop::new(&node_params, Instant::now()),
        stage,
        out,
        map_file,
        inputs,
        answers,
    };
    if !node.stage.map().experiences().is_empty() {
        let file = node.map_file.as_ref().map_or("".into(), |f| f.display().to_string());
        rosrust::ros_info!("loaded {} experiences from {file}", node.stage.map().experiences().len());
        node.out.map(node.stage.map());
    }
    while rosrust::is_ok() {
        if !node.step(&rx)? {
            break;
        }
    }
    while let Ok(m) = rx.try_recv() {
        node.handle(m); // what arrived before shutdown
    }
    node.finish()
}

/// The map in `map_file` (a new one when there is none or it does not exist yet).
fn load(map_file: Option<&std::path::Path>) -> anyhow::Result<ExperienceMap> {
    let slam = params::slam_params()?;
    let (params, odometry) = (slam.expmap, slam.odometry);
    Ok(match map_file {
        Some(f) => {
            ExperienceMap::load_or_new(f, params, odometry).with_context(|| format!("~map_file {}", f.display()))?
        }
        None => ExperienceMap::new(params, odometry),
    })
}

/// The running node: its stage, outputs and inputs, and the loop's timing decisions.
struct Node {
    stage: MapStage,
    out: Out,
    map_file: Option<std::path::PathBuf>,
    inputs: [node::Input; 2],
    answers: node::Input,
    sync: node::Publisher<std_msgs::Header>,
    timing: MapLoop,
}

impl Node {
    /// This map's sync message: its experience count and the stamp of its last applied action.
    fn sync_msg(&self) -> std_msgs::Header {
        let m = self.stage.map();
        std_msgs::Header {
            seq: m.experiences().len() as u32,
            stamp: convert::stamp_to_ros(m.last_action().unwrap_or_default()),
            frame_id: String::new(),
        }
    }

    /// One turn of the loop: announce, release, receive, flush, re-sync, save, publish. `false` when
    /// every input is gone.
    fn step(&mut self, rx: &mpsc::Receiver<In>) -> anyhow::Result<bool> {
        let topics = self.out.topics.clone();
        // Announce this map once the attractor's publishers are connected, so that its answer arrives.
        if self.timing.announce(self.inputs[1].publisher_count() > 0 && self.answers.publisher_count() > 0) {
            node::send(&self.sync, &topics.map_sync(), self.sync_msg());
        }
        self.release_if_unanswered();
        match rx.recv_timeout(Duration::from_millis(20)) {
            Ok(m) => {
                self.handle(m);
                self.out.corrections(self.stage.poll());
                self.timing.input(Instant::now());
            }
            Err(mpsc::RecvTimeoutError::Timeout) => {}
            Err(mpsc::RecvTimeoutError::Disconnected) => return Ok(false),
        }
        if self.timing.flush(Instant::now()) {
            self.out.corrections(self.stage.flush());
            // idle: the end of a bag, where the offline run solves for the deferred loop closures too
            self.stage.solve_deferred();
        }
        if self.stage.take_sync_request() {
            self.timing.hold_again(Instant::now()); // the stage holds again until the attractor answers
            let m = self.sync_msg();
            rosrust::ros_warn!(
                "actions after {} were lost on the way: asking the attractor for them again",
                convert::stamp_from_ros(m.stamp)
            );
            node::send(&self.sync, &topics.map_sync(), m);
        }
        if self.timing.save().due(Instant::now()) {
            self.save()?;
            self.timing.save().done(Instant::now());
        }
        if self.timing.publish().due(Instant::now()) {
            log_problems(&mut self.stage);
            self.out.map(self.stage.map());
            self.timing.publish().done(Instant::now());
        }
        Ok(true)
    }

    /// Stops holding when no attractor answers (none running, or a test node driving the map).
    fn release_if_unanswered(&mut self) {
        let attractor_up = self.answers.publisher_count() > 0;
        let Some(why) = self.timing.release(Instant::now(), self.stage.holding(), attractor_up) else { return };
        match why {
            Release::NoAttractor { sync_wait } => {
                rosrust::ros_info!(
                    "no publisher on {} after {sync_wait:?}: not waiting for a replay",
                    self.answers.topic()
                );
            }
            Release::NoAnswer { waited } => {
                rosrust::ros_warn!(
                    "no answer from the attractor on {} after {waited:?}; going on",
                    self.answers.topic()
                );
            }
        }
        self.stage.release();
        self.out.corrections(self.stage.poll()); // what was held is applied now
        self.timing.changed();
    }

    fn handle(&mut self, m: In) {
        let (stage, out) = (&mut self.stage, &mut self.out);
        match m {
            In::Odom(m) => stage.push_odometry(convert::odometry(&m)),
            In::Action(m) => match convert::action(&m) {
                Ok(a) => {
                    out.last = out.last.max(a.stamp);
                    out.visited.push(a.dest_id);
                    if let Some(c) = stage.push_action(a) {
                        out.corrections(vec![c]); // a restarted attractor waits for it
                    }
                }
                Err(e) => {
                    out.dropped += 1;
                    rosrust::ros_warn!("action on {} not used: {e}", out.topics.action());
                }
            },
            In::Sync(h) => {
                if stage.holding() {
                    let last = convert::stamp_from_ros(h.stamp);
                    rosrust::ros_info!("the attractor sent {} actions again; its last is at {last}", h.seq);
                    stage.release_after((last != Stamp::default()).then_some(last), h.seq as usize);
                }
            }
        }
    }

    fn save(&self) -> anyhow::Result<()> {
        if let Some(f) = &self.map_file {
            self.stage.map().save(f).with_context(|| format!("saving ~map_file {}", f.display()))?;
        }
        Ok(())
    }

    /// At shutdown: apply everything held or buffered, publish, report and save.
    fn finish(mut self) -> anyhow::Result<()> {
        let stage = &mut self.stage;
        stage.release();
        self.out.corrections(stage.flush());
        stage.solve_deferred();
        log_problems(stage);
        self.out.map(stage.map());
        let received: Vec<String> = self.inputs.iter().map(|i| format!("{} on {}", i.received(), i.topic())).collect();
        rosrust::ros_info!("received {}; dropped {} bad actions", received.join(", "), self.out.dropped);
        rosrust::ros_info!("stage: {}", stage.counts());
        let m = stage.map();
        rosrust::ros_info!(
            "{} experiences, {} links, {} corrections published",
            m.experiences().len(),
            m.links().len(),
            self.out.corrections
        );
        if let Some(f) = &self.map_file {
            self.save()?;
            rosrust::ros_info!("saved the map to {}", f.display());
        }
        Ok(())
    }
}

fn log_problems(stage: &mut MapStage) {
    for w in stage.take_warnings() {
        rosrust::ros_warn!("{w}");
    }
    for e in stage.take_errors() {
        rosrust::ros_warn!("action refused: {e}");
    }
}

fn main() -> std::process::ExitCode {
    node::main(run)
}
