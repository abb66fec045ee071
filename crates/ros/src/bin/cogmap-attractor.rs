//! `attractor`: the Bayesian attractor network of HD and grid cells (Zeng et al. §2.1, §2.3).
//!
//! Subscribes `<root>/odom`, `<root>/LocalView/Template` and `<root>/ExperienceMap/Correction`;
//! publishes `<root>/Attractor/TopologicalAction`, `<root>/Attractor/Phases` (after every
//! correction and on flush) and, every `~activity_period` s (default 0.2; 0 = never), the ring and
//! torus activity images `<root>/Attractor/HdActivity` and `GridActivity`. Inputs are ordered by
//! header stamp inside `AttractorStage`, so the result does not depend on playback rate. After
//! `~idle_flush` s without input (default 2) the stage is flushed, so a missing experience map never
//! holds it back. Parameters of the network: the `~attractor` section of `config/irat.yaml`.
//! With `~map_file` set, the whole stage is saved to `<map_file>.attractor` before any action is
//! published, every `~save_period` s (default 1) and at shutdown, and loaded at start; on every
//! `ExperienceMap/Sync` the actions the map has not got are sent again (`cogmap_ros::restart`).
use cogmap_core::Stamp;
use cogmap_msgs::{cogmap, convert, nav_msgs, sensor_msgs, std_msgs};
use cogmap_pipeline::AttractorStage;
use cogmap_ros::node_params::AttractorNode;
use cogmap_ros::schedule::{AttractorLoop, Step};
use cogmap_ros::{convert as ros_convert, node, params, restart, topics::Topics};
use std::sync::mpsc;
use std::time::{Duration, Instant};

/// Side of the activity images in cells (the ring is `ACTIVITY_CELLS × 2`, the torus square).
const ACTIVITY_CELLS: usize = 72;
/// Each ring row is drawn this many pixels high.
const RING_ROW_PX: usize = 12;

// Each message is moved once through the channel; boxing the odometry would only add an allocation per message.
#[allow(clippy::large_enum_variant)]
enum In {
    Odom(nav_msgs::Odometry),
    Template(cogmap::ViewTemplate),
    Correction(cogmap::MapCorrection),
    MapSync(std_msgs::Header),
}

struct Out {
    topics: Topics,
    actions: node::Publisher<cogmap::TopologicalAction>,
    phases: node::Publisher<cogmap::ExperiencePhases>,
    hd: node::Publisher<sensor_msgs::Image>,
    grid: node::Publisher<sensor_msgs::Image>,
    sync: node::Publisher<std_msgs::Header>,
    state: Option<restart::AttractorState>,
    published: u64,
    last: Stamp,
}

impl Out {
    /// Saves the state (so that it holds every action the map may get), then publishes `actions`.
    fn emit(&mut self, stage: &AttractorStage, actions: Vec<cogmap_core::TopologicalAction>) -> anyhow::Result<()> {
        if actions.is_empty() {
            return Ok(());
        }
        if let Some(state) = &self.state {
            state.save(stage, false)?;
        }
        self.actions(&actions);
        Ok(())
    }
    /// A map (re)started with its actions up to `h.stamp`: send it the later ones, then say so.
    fn resync(&mut self, stage: &AttractorStage, h: &std_msgs::Header) {
        let t = convert::stamp_from_ros(h.stamp);
        let again = stage.actions_after((t != Stamp::default()).then_some(t));
        if stage.attractor().experiences().len() < h.seq as usize {
            rosrust::ros_err!(
                "the experience map has {} experiences, this attractor {}: start it with the map's ~map_file state",
                h.seq,
                stage.attractor().experiences().len()
            );
        }
        rosrust::ros_info!("the experience map has its actions up to {t}: sending {} again", again.len());
        self.actions(again);
        let last = stage.actions_after(None).last().map_or(Stamp::default(), |a| a.stamp);
        let answer =
            std_msgs::Header { seq: again.len() as u32, stamp: convert::stamp_to_ros(last), frame_id: String::new() };
        node::send(&self.sync, &self.topics.attractor_sync(), answer);
    }
    fn actions(&mut self, actions: &[cogmap_core::TopologicalAction]) {
        for &a in actions {
            self.last = self.last.max(a.stamp);
            if node::send(&self.actions, &self.topics.action(), convert::action_msg(&a)) {
                self.published += 1;
            }
        }
    }
    fn phases(&self, stage: &AttractorStage) {
        let msg = ros_convert::phases_msg(self.last, stage.attractor().experiences());
        node::send(&self.phases, &self.topics.phases(), msg);
    }
    fn activity(&self, stage: &AttractorStage) {
        let a = stage.attractor();
        let n = ACTIVITY_CELLS;
        let ring = ros_convert::upscale(&a.hd_activity(n), n, 2, 4, RING_ROW_PX);
        let hd = ros_convert::mono8(self.last, "", (4 * n) as u32, (2 * RING_ROW_PX) as u32, ring);
        node::send(&self.hd, &self.topics.hd_activity(), hd);
        let torus = ros_convert::upscale(&a.grid_activity(n), n, n, 4, 4);
        node::send(
            &self.grid,
            &self.topics.grid_activity(),
            ros_convert::mono8(self.last, "", (4 * n) as u32, (4 * n) as u32, torus),
        );
    }
}

fn run() -> anyhow::Result<()> {
    node::init("attractor");
    let topics = cogmap_ros::topics::from_param()?;
    let node_params = AttractorNode::read()?;
    let state = node_params.map_file().map(|f| restart::AttractorState::new(restart::companion(&f, ".attractor")));
    let mut stage = load(state.as_ref())?;
    let mut out = Out {
        sync: node::publisher(&topics.attractor_sync())?,
        state,
        actions: node::publisher(&topics.action())?,
        phases: node::publisher(&topics.phases())?,
        hd: node::publisher(&topics.hd_activity())?,
        grid: node::publisher(&topics.grid_activity())?,
        topics: topics.clone(),
        published: 0,
        last: Stamp::default(),
    };
    let (tx, rx) = mpsc::channel();
    let inputs = [
        node::forward(&topics.odom(), &tx, In::Odom)?,
        node::forward(&topics.template(), &tx, In::Template)?,
        node::forward(&topics.correction(), &tx, In::Correction)?,
        node::forward(&topics.map_sync(), &tx, In::MapSync)?,
    ];
    drop(tx);
    let mut timing = AttractorLoop::new(&node_params, Instant::now());
    while rosrust::is_ok() {
        if !step(&mut stage, &mut out, &mut timing, &rx, node_params.idle_flush())? {
            break;
        }
    }
    while let Ok(m) = rx.try_recv() {
        handle(&mut stage, m); // what arrived before shutdown
    }
    let a = stage.flush();
    out.emit(&stage, a)?;
    if let Some(s) = &out.state {
        s.save(&stage, true)?;
        rosrust::ros_info!("saved the attractor's state to {}", s.path().display());
    }
    out.phases(&stage);
    out.activity(&stage);
    let received: Vec<String> = inputs.iter().map(|i| format!("{} on {}", i.received(), i.topic())).collect();
    rosrust::ros_info!("received {}; published {} actions", received.join(", "), out.published);
    rosrust::ros_info!("stage: {}", stage.counts());
    Ok(())
}

/// The stage saved in `state`, or a new one when there is no state file (yet).
fn load(state: Option<&restart::AttractorState>) -> anyhow::Result<AttractorStage> {
    let slam = params::slam_params()?;
    let loaded = match state {
        Some(s) => s.load(&slam.attractor, &slam.odometry)?,
        None => None,
    };
    if let (Some(st), Some(s)) = (&loaded, state) {
        rosrust::ros_info!(
            "loaded {} experiences, {} actions from {}",
            st.attractor().experiences().len(),
            st.actions_after(None).len(),
            s.path().display()
        );
    }
    Ok(loaded.unwrap_or_else(|| AttractorStage::new(slam.attractor, slam.odometry)))
}

/// One turn of the loop: receive, idle flush, re-send an unanswered edge, save, draw the activity.
/// `false` when every input is gone. The decisions are `timing`'s (`cogmap_ros::schedule`).
fn step(
    stage: &mut AttractorStage,
    out: &mut Out,
    timing: &mut AttractorLoop,
    rx: &mpsc::Receiver<In>,
    idle_flush: Duration,
) -> anyhow::Result<bool> {
    match rx.recv_timeout(Duration::from_millis(20)) {
        Ok(In::MapSync(h)) => out.resync(stage, &h),
        Ok(m) => {
            let correction = matches!(m, In::Correction(_));
            handle(stage, m);
            let a = match timing.input(Instant::now(), correction) {
                Step::Flush => stage.flush(),
                Step::Poll => stage.poll(),
            };
            out.emit(stage, a)?;
            if correction {
                out.phases(stage);
            }
        }
        Err(mpsc::RecvTimeoutError::Timeout) => {}
        Err(mpsc::RecvTimeoutError::Disconnected) => return Ok(false),
    }
    if timing.flush(Instant::now()) {
        if let Some(t) = stage.waiting_for_correction() {
            rosrust::ros_warn!("no MapCorrection for the CREATE_EDGE at {t} after {idle_flush:?}; going on without it");
        }
        let a = stage.flush();
        out.emit(stage, a)?;
        out.phases(stage);
    }
    // Waiting for a correction while the input goes on: the CREATE_EDGE (or its correction) may
    // have been lost across a restart; send it again (the map answers a repeat with the correction).
    let waiting = stage.waiting_for_correction();
    if timing.resend(Instant::now(), waiting) {
        if let Some(a) = stage.actions_after(None).last().filter(|a| Some(a.stamp) == waiting).copied() {
            rosrust::ros_warn!(
                "no MapCorrection for the CREATE_EDGE at {} after {idle_flush:?}: sending it again",
                a.stamp
            );
            out.actions(&[a]);
        }
    }
    if timing.save().due(Instant::now()) {
        if let Some(s) = &out.state {
            s.save(stage, false)?;
        }
        timing.save().done(Instant::now());
    }
    if timing.activity(Instant::now()) {
        out.activity(stage);
    }
    Ok(true)
}

fn handle(stage: &mut AttractorStage, m: In) {
    match m {
        In::Odom(m) => stage.push_odometry(convert::odometry(&m)),
        In::Template(m) => stage.push_template(convert::view_template(&m)),
        In::Correction(m) => stage.push_correction(convert::correction(&m)),
        In::MapSync(_) => {}
    }
}

fn main() -> std::process::ExitCode {
    node::main(run)
}
