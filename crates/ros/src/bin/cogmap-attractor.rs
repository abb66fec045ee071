//! `attractor`: the Bayesian attractor network of HD and grid cells (Zeng et al. §2.1, §2.3).
//!
//! Subscribes `<root>/odom`, `<root>/LocalView/Template` and `<root>/ExperienceMap/Correction`;
//! publishes `<root>/Attractor/TopologicalAction`, `<root>/Attractor/Phases` (after every
//! correction and on flush) and, every `~activity_period` s (default 0.2; 0 = never), the ring and
//! torus activity images `<root>/Attractor/HdActivity` and `GridActivity`. Inputs are ordered by
//! header stamp inside `AttractorStage`, so the result does not depend on playback rate. After
//! `~idle_flush` s without input (default 2) the stage is flushed, so a missing experience map never
//! holds it back. Parameters of the network: the `~attractor` section of `config/irat.yaml`.
use cogmap_core::Stamp;
use cogmap_msgs::{cogmap, convert, nav_msgs, sensor_msgs};
use cogmap_pipeline::AttractorStage;
use cogmap_ros::{convert as ros_convert, node, params, topics::Topics};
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
}

struct Out {
    topics: Topics,
    actions: node::Publisher<cogmap::TopologicalAction>,
    phases: node::Publisher<cogmap::ExperiencePhases>,
    hd: node::Publisher<sensor_msgs::Image>,
    grid: node::Publisher<sensor_msgs::Image>,
    published: u64,
    last: Stamp,
}

impl Out {
    fn actions(&mut self, actions: Vec<cogmap_core::TopologicalAction>) {
        for a in actions {
            self.last = a.stamp;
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
    let topics = Topics::from_param()?;
    let attractor = params::slam_params()?.attractor;
    let idle_flush = Duration::from_secs_f64(params::get_or("~idle_flush", 2.0)?);
    let activity_period: f64 = params::get_or("~activity_period", 0.2)?;
    let mut stage = AttractorStage::new(attractor);
    let mut out = Out {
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
    ];
    drop(tx);
    // Idle flushing: after `idle_flush` without input everything buffered is processed; while the
    // input stays quiet, each correction that arrives (for an edge the flush emitted) is applied and
    // flushed at once, as the offline pipeline drains its stages at the end.
    let (mut last_input, mut last_activity) = (Instant::now(), Instant::now());
    let (mut pending, mut draining) = (false, false);
    while rosrust::is_ok() {
        match rx.recv_timeout(Duration::from_millis(20)) {
            Ok(m) => {
                let correction = matches!(m, In::Correction(_));
                handle(&mut stage, m);
                if correction && draining {
                    out.actions(stage.flush());
                } else {
                    (pending, draining) = (true, false);
                    last_input = Instant::now();
                    out.actions(stage.poll());
                }
                if correction {
                    out.phases(&stage);
                }
            }
            Err(mpsc::RecvTimeoutError::Timeout) => {}
            Err(mpsc::RecvTimeoutError::Disconnected) => break,
        }
        if pending && last_input.elapsed() >= idle_flush {
            if let Some(t) = stage.waiting_for_correction() {
                rosrust::ros_warn!(
                    "no MapCorrection for the CREATE_EDGE at {t} after {idle_flush:?}; going on without it"
                );
            }
            out.actions(stage.flush());
            out.phases(&stage);
            (pending, draining) = (false, true);
        }
        if activity_period > 0.0 && last_activity.elapsed().as_secs_f64() >= activity_period {
            out.activity(&stage);
            last_activity = Instant::now();
        }
    }
    while let Ok(m) = rx.try_recv() {
        handle(&mut stage, m); // what arrived before shutdown
    }
    out.actions(stage.flush());
    out.phases(&stage);
    out.activity(&stage);
    let received: Vec<String> = inputs.iter().map(|i| format!("{} on {}", i.received(), i.topic())).collect();
    rosrust::ros_info!("received {}; published {} actions", received.join(", "), out.published);
    rosrust::ros_info!("stage: {}", stage.counts());
    Ok(())
}

fn handle(stage: &mut AttractorStage, m: In) {
    match m {
        In::Odom(m) => stage.push_odometry(convert::odometry(&m)),
        In::Template(m) => stage.push_template(convert::view_template(&m)),
        In::Correction(m) => stage.push_correction(convert::correction(&m)),
    }
}

fn main() -> std::process::ExitCode {
    node::main(run)
}
