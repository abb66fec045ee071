//! `smoke_talker`: publishes one known ViewTemplate and TopologicalAction at 10 Hz until shut down,
//! proving that a Rust node, the master and the generated message types work together.
//!
//! Parameters: `~template_id` (default 7), `~topic_root` (default `irat_red`).
use cogmap_msgs::convert;
use cogmap_ros::{node, params, smoke};
use std::process::ExitCode;

fn run() -> anyhow::Result<()> {
    node::init("smoke_talker");
    let topics = cogmap_ros::topics::from_param()?;
    let id: u32 = params::get_or("~template_id", 7)?;
    let templates = node::publisher(&topics.template())?;
    let actions = node::publisher(&topics.action())?;
    let vt = convert::view_template_msg(&smoke::template(id));
    let action = convert::action_msg(&smoke::action());
    rosrust::ros_info!("publishing template {id} on {} and an action on {}", topics.template(), topics.action());
    let rate = rosrust::rate(10.0);
    let mut sent = 0u64;
    while rosrust::is_ok() {
        if node::send(&templates, &topics.template(), vt.clone())
            && node::send(&actions, &topics.action(), action.clone())
        {
            sent += 1;
        }
        rate.sleep();
    }
    rosrust::ros_info!("sent {sent} template/action pairs");
    Ok(())
}

fn main() -> ExitCode {
    match run() {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("smoke_talker: error: {e:#}");
            ExitCode::FAILURE
        }
    }
}
