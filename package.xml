<?xml version="1.0"?>
<package format="2">
  <name>cogmap</name>
  <version>0.1.0</version>
  <description>
    Brain-inspired SLAM after Zeng, Li and Si: a Bayesian attractor network of head-direction and grid
    cells, OpenRatSLAM's local view cells and a Huber-robust least-squares experience map, as rosrust nodes.
  </description>
  <maintainer email="cogmap@example.invalid">cogmap developers</maintainer>
  <license>BSD-3-Clause</license>
  <buildtool_depend>catkin</buildtool_depend>
  <depend>std_msgs</depend>
  <depend>geometry_msgs</depend>
  <depend>sensor_msgs</depend>
  <depend>nav_msgs</depend>
  <depend>visualization_msgs</depend>
  <depend>tf2_msgs</depend>
  <exec_depend>rosbag</exec_depend>
  <exec_depend>rviz</exec_depend>
  <test_depend>rostest</test_depend>
</package>
