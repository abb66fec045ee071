//! ROS 1 bag format 2.0: time-ordered reader on the rosbag crate, and a writer.
