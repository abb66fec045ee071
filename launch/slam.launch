<!-- The three algorithm nodes of cogmap, for `rosbag play` with its clock option or a live robot:
       roslaunch cogmap slam.launch            then   rosbag play (clock option) irat_aus_28112011.bag
       roslaunch cogmap slam.launch use_sim_time:=false     (live robot: wall time)
     The nodes order their inputs by header stamp, not by arrival or clock, so use_sim_time only
     matters for rviz and tf. Use a large queue when playing: `rosbag play` never waits for them. -->
<launch>
  <arg name="topic_root" default="irat_red" doc="topic root of the robot's topics"/>
  <arg name="config" default="$(find cogmap)/config/irat.yaml" doc="parameter file (sections view, odometry, attractor, expmap)"/>
  <arg name="calibration" default="" doc="a calibration loaded over the parameter file, e.g. config/calibration/irat-distance.yaml (only the keys it has change)"/>
  <arg name="map_file" default="" doc="experience map file: loaded at start if it exists, saved while it changes and at shutdown; the attractor and local view keep their state beside it (MAP.attractor, MAP.templates), so a node killed and restarted continues"/>
  <arg name="respawn" default="false" doc="true: roslaunch restarts a pipeline node that dies (with map_file set it continues where it was)"/>
  <arg name="idle_flush" default="2.0" doc="seconds without input after which the attractor flushes"/>
  <arg name="rviz" default="false" doc="true starts rviz with config/cogmap.rviz"/>
  <arg name="required" default="false" doc="true: shut the launch down when a node dies"/>
  <arg name="use_sim_time" default="true" doc="true when a bag is played with its clock option"/>

  <param name="use_sim_time" value="$(arg use_sim_time)"/>

  <node pkg="cogmap" type="local_view" name="local_view" output="screen" required="$(arg required)" respawn="$(arg respawn)">
    <rosparam command="load" file="$(arg config)"/>
    <rosparam if="$(eval calibration != '')" command="load" file="$(arg calibration)"/>
    <param name="topic_root" value="$(arg topic_root)"/>
    <param name="map_file" value="$(arg map_file)"/>
  </node>

  <node pkg="cogmap" type="attractor" name="attractor" output="screen" required="$(arg required)" respawn="$(arg respawn)">
    <rosparam command="load" file="$(arg config)"/>
    <rosparam if="$(eval calibration != '')" command="load" file="$(arg calibration)"/>
    <param name="topic_root" value="$(arg topic_root)"/>
    <param name="idle_flush" value="$(arg idle_flush)"/>
    <param name="map_file" value="$(arg map_file)"/>
  </node>

  <node pkg="cogmap" type="experience_map" name="experience_map" output="screen" required="$(arg required)" respawn="$(arg respawn)">
    <rosparam command="load" file="$(arg config)"/>
    <rosparam if="$(eval calibration != '')" command="load" file="$(arg calibration)"/>
    <param name="topic_root" value="$(arg topic_root)"/>
    <param name="map_file" value="$(arg map_file)"/>
  </node>

  <node if="$(arg rviz)" pkg="rviz" type="rviz" name="rviz" args="-d $(find cogmap)/config/cogmap.rviz"/>
</launch>
