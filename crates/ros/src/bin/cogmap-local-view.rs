//! `local_view`: the local view cells (Zeng et al. §2; OpenRatSLAM `ratslam_lv`).
//!
//! Subscribes `<root>/camera/image/compressed` (or `<root>/camera/image` with
//! `~image_transport: raw`), publishes one `<root>/LocalView/Template` per decoded image with
//! stamp = image stamp, and every `~image_every` images (default 10; 0 = never) the current view
//! beside its matched template on `<root>/LocalView/TemplateImage`. Parameters of the cells: the
//! `~view` section of `config/irat.yaml`. With `~map_file` set, every template is appended to
//! `<map_file>.templates` before its id is published and restored from it at start
//! (`cogmap_ros::restart::TemplateJournal`).
//!
//! A compressed image is decoded and made into its view (steps 1–3 of the match) on the subscription's
//! own thread as it arrives, and matched on the node's thread in arrival order, so that decoding the
//! next image overlaps matching this one: the same templates as decoding on one thread
//! ([`ViewStage::preparer`]).
use cogmap_core::Stamp;
use cogmap_msgs::{convert, sensor_msgs};
use cogmap_pipeline::ViewStage;
use cogmap_ros::node_params::LocalViewNode;
use cogmap_ros::{convert as ros_convert, node, params, restart, topics::Topics};
use cogmap_view::{PreparedView, ViewError};
use std::sync::{mpsc, Mutex};
use std::time::Duration;

enum In {
    /// A compressed image's stamp and its view, prepared on the subscription's thread.
    Prepared(Stamp, Result<PreparedView, ViewError>),
    Raw(sensor_msgs::Image),
}

fn run() -> anyhow::Result<()> {
    node::init("local_view");
    let topics = cogmap_ros::topics::from_param()?;
    let view = params::slam_params()?.view;
    let node_params = LocalViewNode::read()?;
    let (raw, image_every) = (node_params.raw(), node_params.image_every);
    let mut stage = ViewStage::new(view)?;
    let mut journal = match node_params.map_file() {
        None => None,
        Some(map_file) => {
            let path = restart::companion(&map_file, ".templates");
            let (j, n) = restart::TemplateJournal::open(path, &mut stage)?;
            rosrust::ros_info!("restored {n} templates from {}", j.path().display());
            Some(j)
        }
    };
    let templates = node::publisher(&topics.template())?;
    let pictures = node::publisher(&topics.template_image())?;
    let (tx, rx) = mpsc::channel();
    let input = if raw {
        node::forward(&topics.camera_raw(), &tx, In::Raw)?
    } else {
        // One subscription thread calls this, in arrival order; the lock is never contended.
        let preparer = Mutex::new(stage.preparer());
        node::forward(&topics.camera_compressed(), &tx, move |m: sensor_msgs::CompressedImage| {
            let mut preparer = preparer.lock().unwrap_or_else(std::sync::PoisonError::into_inner);
            In::Prepared(convert::stamp_from_ros(m.header.stamp), preparer.compressed(&m.format, &m.data))
        })?
    };
    drop(tx);
    rosrust::ros_info!("local view cells on {} → {}", input.topic(), topics.template());
    let (mut processed, mut dropped) = (0u64, 0u64);
    let mut handle = |m: In| {
        let (stamp, result) = match m {
            In::Prepared(stamp, prepared) => (stamp, stage.handle_prepared(stamp, prepared)),
            In::Raw(m) => {
                let stamp = convert::stamp_from_ros(m.header.stamp);
                let image = cogmap_view::from_raw(&m.encoding, m.width, m.height, m.step, &m.data);
                (stamp, image.map_err(cogmap_view::ViewError::from).and_then(|i| stage.handle_image(stamp, &i)))
            }
        };
        let result = result.map_err(anyhow::Error::from).and_then(|vt| match &mut journal {
            Some(j) => j.append_new(&stage).map(|()| vt).map_err(anyhow::Error::from),
            None => Ok(vt),
        });
        match result {
            Ok(vt) => {
                processed += 1;
                node::send(&templates, &topics.template(), convert::view_template_msg(&vt));
                if image_every > 0 && processed % image_every == 1 % image_every {
                    publish_picture(&stage, &pictures, &topics, stamp);
                }
            }
            Err(e) => {
                dropped += 1;
                rosrust::ros_warn!("image at {stamp} on {} not used: {e:#}", input.topic());
            }
        }
    };
    while rosrust::is_ok() {
        match rx.recv_timeout(Duration::from_millis(100)) {
            Ok(m) => handle(m),
            Err(mpsc::RecvTimeoutError::Timeout) => {}
            Err(mpsc::RecvTimeoutError::Disconnected) => break,
        }
    }
    while let Ok(m) = rx.try_recv() {
        handle(m); // drain what arrived before shutdown
    }
    rosrust::ros_info!(
        "received {} images, published {processed} templates, dropped {dropped}; {} templates learned",
        input.received(),
        stage.cells().template_count()
    );
    Ok(())
}

fn publish_picture(stage: &ViewStage, to: &node::Publisher<sensor_msgs::Image>, topics: &Topics, stamp: Stamp) {
    if let Some(image) = stage.cells().side_by_side(4) {
        node::send(to, &topics.template_image(), ros_convert::view_image(stamp, image));
    }
}

fn main() -> std::process::ExitCode {
    node::main(run)
}
