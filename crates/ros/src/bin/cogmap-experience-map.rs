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
//! odometry is integrated. Parameters of the map: the `~expmap` section of `config/irat.yaml`.
use anyhow::Context;
use cogmap_core::{MapCorrection, Stamp};
use cogmap_expmap::ExperienceMap;
use cogmap_msgs::{cogmap, convert, geometry_msgs, nav_msgs, std_msgs, tf2_msgs, visualization_msgs};
use cogmap_pipeline::MapStage;
use cogmap_ros::node_params::MapNode;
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
    let slam = params::slam_params()?;
    let (params, odometry) = (slam.expmap, slam.odometry);
    let node_params = MapNode::read()?;
    let map_file = node_params.map_file();
    let secs = Duration::from_secs_f64;
    let (idle_flush, period) = (secs(node_params.idle_flush_s), secs(node_params.publish_period_s));
    let (save_period, sync_wait) = (secs(node_params.save_period_s), secs(node_params.sync_wait_s));
    let map = match &map_file {
        Some(f) => {
            ExperienceMap::load_or_new(f, params, odometry).with_context(|| format!("~map_file {}", f.display()))?
        }
        None => ExperienceMap::new(params, odometry),
    };
    let loaded = map.experiences().len();
    let mut stage = MapStage::with_map(map);
    stage.hold(); // until the attractor has sent again what this map missed (cogmap_ros::restart)
    let mut out = Out {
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
    };
    if loaded > 0 {
        rosrust::ros_info!(
            "loaded {loaded} experiences from {}",
            map_file.as_ref().map_or("".into(), |f| f.display().to_string())
        );
        out.map(stage.map());
    }
    let (tx, rx) = mpsc::channel();
    let inputs = [node::forward(&topics.odom(), &tx, In::Odom)?, node::forward(&topics.action(), &tx, In::Action)?];
    let answers = node::forward(&topics.attractor_sync(), &tx, In::Sync)?;
    drop(tx);
    let sync = latched::<std_msgs::Header>(&topics.map_sync())?;
    let sync_msg = |stage: &MapStage| {
        let m = stage.map();
        std_msgs::Header {
            seq: m.experiences().len() as u32,
            stamp: convert::stamp_to_ros(m.last_action().unwrap_or_default()),
            frame_id: String::new(),
        }
    };
    stage.resync_on_gaps(true);
    let started = Instant::now();
    // When the current hold began: at the start (waiting for the attractor's replay), or at a gap.
    let mut hold_since = started;
    let mut sync_sent = false;
    let handle = |stage: &mut MapStage, out: &mut Out, m: In| match m {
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
                rosrust::ros_warn!("action on {} not used: {e}", topics.action());
            }
        },
        In::Sync(h) => {
            if stage.holding() {
                let last = convert::stamp_from_ros(h.stamp);
                rosrust::ros_info!("the attractor sent {} actions again; its last is at {last}", h.seq);
                stage.release_after((last != Stamp::default()).then_some(last), h.seq as usize);
            }
        }
    };
    let save = |stage: &MapStage| -> anyhow::Result<()> {
        if let Some(f) = &map_file {
            stage.map().save(f).with_context(|| format!("saving ~map_file {}", f.display()))?;
        }
        Ok(())
    };
    let (mut last_input, mut last_publish, mut pending, mut changed) = (Instant::now(), Instant::now(), false, false);
    let (mut last_save, mut unsaved) = (Instant::now(), false);
    while rosrust::is_ok() {
        // Announce this map once the attractor's publishers are connected, so that its answer arrives.
        if !sync_sent && inputs[1].publisher_count() > 0 && answers.publisher_count() > 0 {
            node::send(&sync, &topics.map_sync(), sync_msg(&stage));
            sync_sent = true;
        }
        // No attractor that answers (none running, or a test node driving the map): go on.
        if stage.holding() && answers.publisher_count() == 0 && started.elapsed() >= sync_wait {
            rosrust::ros_info!("no publisher on {} after {sync_wait:?}: not waiting for a replay", answers.topic());
            stage.release();
            out.corrections(stage.poll()); // what was held is applied now
            (changed, unsaved) = (true, true);
        }
        if stage.holding() && hold_since.elapsed() >= idle_flush + idle_flush {
            rosrust::ros_warn!(
                "no answer from the attractor on {} after {:?}; going on",
                answers.topic(),
                hold_since.elapsed()
            );
            stage.release();
            out.corrections(stage.poll());
            (changed, unsaved) = (true, true);
        }
        match rx.recv_timeout(Duration::from_millis(20)) {
            Ok(m) => {
                handle(&mut stage, &mut out, m);
                out.corrections(stage.poll());
                (last_input, pending, changed, unsaved) = (Instant::now(), true, true, true);
            }
            Err(mpsc::RecvTimeoutError::Timeout) => {}
            Err(mpsc::RecvTimeoutError::Disconnected) => break,
        }
        if pending && last_input.elapsed() >= idle_flush {
            out.corrections(stage.flush());
            (pending, changed, unsaved) = (false, true, true);
        }
        if stage.take_sync_request() {
            hold_since = Instant::now(); // the stage holds again until the attractor answers this request
            let m = sync_msg(&stage);
            rosrust::ros_warn!(
                "actions after {} were lost on the way: asking the attractor for them again",
                convert::stamp_from_ros(m.stamp)
            );
            node::send(&sync, &topics.map_sync(), m);
        }
        if unsaved && last_save.elapsed() >= save_period {
            save(&stage)?;
            (last_save, unsaved) = (Instant::now(), false);
        }
        if changed && last_publish.elapsed() >= period {
            log_problems(&mut stage);
            out.map(stage.map());
            (last_publish, changed) = (Instant::now(), false);
        }
    }
    while let Ok(m) = rx.try_recv() {
        handle(&mut stage, &mut out, m); // what arrived before shutdown
    }
    stage.release();
    out.corrections(stage.flush());
    log_problems(&mut stage);
    out.map(stage.map());
    let received: Vec<String> = inputs.iter().map(|i| format!("{} on {}", i.received(), i.topic())).collect();
    let m = stage.map();
    rosrust::ros_info!("received {}; dropped {} bad actions", received.join(", "), out.dropped);
    rosrust::ros_info!("stage: {}", stage.counts());
    rosrust::ros_info!(
        "{} experiences, {} links, {} corrections published",
        m.experiences().len(),
        m.links().len(),
        out.corrections
    );
    if let Some(f) = &map_file {
        save(&stage)?;
        rosrust::ros_info!("saved the map to {}", f.display());
    }
    Ok(())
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
