//! The analysis behind `cogmap bag check` (in the spirit of cartographer's `rosbag_validate`).
