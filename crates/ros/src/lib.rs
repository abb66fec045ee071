//! # cogmap-ros
//!
//! cogmap's four ROS 1 nodes (rosrust) and the helpers they and the rostest nodes share. The nodes
//! are thin adapters in the cartographer_ros sense: constants, conversions and wiring. All
//! algorithm work happens in `cogmap-pipeline`'s stages, which the offline pipeline calls in the same
//! order, so a ROS run and an offline run of one bag give the same map.
//!
//! - [`topics`]: every topic name (relative to `~topic_root`, default `irat_red`) and queue size;
//! - [`params`]: `~` parameters into the crates' serde `Params`, errors naming the key;
//! - [`node_params`]: each node's own parameters (periods, files, the replayer's slice), one struct per node;
//! - [`convert`]: algorithm-crate values (view images, activity, stored phases) into messages;
//! - [`node`]: start-up that waits for the master, subscriptions that only forward into one
//!   channel, wait loops that stop on shutdown;
//! - [`replay`]: the replayer's slice, pacing and progress line;
//! - [`restart`]: what each node saves so that it survives a kill -9 and how a restarted node
//!   re-synchronises with the others;
//! - [`schedule`]: the timing decisions of the attractor's and the experience map's loops (idle flush,
//!   saves, publications, the re-synchronisation hold), as state machines fed with events and the time;
//! - [`rostest`]: what every Rust rostest node shares: the JUnit writer (`--gtest_output=xml:PATH`), the set-up
//!   of a bag test and its offline reference, the receive loops, the checks of a published map.
//!
//! Binaries are named `cogmap-<node>`; roslaunch runs them through the launchers `nodes/<type>`.
//!
//! ```
//! use cogmap_ros::topics::Topics;
//! assert_eq!(Topics::new("irat_red").correction(), "irat_red/ExperienceMap/Correction");
//! ```
pub mod convert;
pub mod node;
pub mod node_params;
pub mod params;
pub mod replay;
pub mod restart;
pub mod rostest;
pub mod schedule;
pub mod smoke;
pub mod topics;
