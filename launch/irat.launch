<!-- cogmap on a bag: replayer -> local_view -> attractor -> experience_map, corrections fed back
     to the attractor (Zeng, Li, Si, Fig. 1), optionally with rviz.
       roslaunch cogmap irat.launch bag:=$PWD/bags/irat_aus_28112011.bag rviz:=true
       roslaunch cogmap irat.launch bag:=... rate:=0      (as fast as the pipeline keeps up)
     Every node loads config/irat.yaml into its private namespace and reads its own section
     (~view, ~odometry, ~attractor, ~expmap). The replayer publishes /clock, so use_sim_time is on. -->
<launch>
  <arg name="bag" doc="path of the bag to play (required)"/>
  <arg name="rate" default="1" doc="1 = real time, 10 = ten times, 0 = as fast as the pipeline keeps up"/>
  <arg name="start" default="0" doc="seconds into the bag to start at"/>
  <arg name="duration" default="0" doc="seconds to play (0 = to the end)"/>
  <arg name="rviz" default="false" doc="true starts rviz with config/cogmap.rviz"/>
  <arg name="topic_root" default="irat_red" doc="topic root of the robot's topics"/>
  <arg name="config" default="$(find cogmap)/config/irat.yaml" doc="parameter file (sections view, odometry, attractor, expmap)"/>
  <arg name="calibration" default="" doc="a calibration loaded over the parameter file (config/calibration/*.yaml; only the keys it has change)"/>
  <arg name="map_file" default="" doc="experience map file: loaded at start if it exists, saved while it changes and at shutdown (the attractor and local view keep MAP.attractor, MAP.templates beside it)"/>
  <arg name="respawn" default="false" doc="true: roslaunch restarts a pipeline node that dies"/>
  <arg name="idle_flush" default="2.0" doc="seconds without input after which the attractor flushes"/>
  <arg name="required" default="false" doc="true: shut the launch down when a pipeline node dies"/>
  <arg name="wait_for_nodes" default="" doc="the replayer also waits until these nodes (names separated by spaces) subscribe to /clock before playing: a test node"/>

  <param name="use_sim_time" value="true"/>

  <include file="$(find cogmap)/launch/slam.launch">
    <arg name="topic_root" value="$(arg topic_root)"/>
    <arg name="config" value="$(arg config)"/>
    <arg name="calibration" value="$(arg calibration)"/>
    <arg name="map_file" value="$(arg map_file)"/>
    <arg name="respawn" value="$(arg respawn)"/>
    <arg name="idle_flush" value="$(arg idle_flush)"/>
    <arg name="rviz" value="$(arg rviz)"/>
    <arg name="required" value="$(arg required)"/>
    <arg name="use_sim_time" value="true"/>
  </include>

  <node pkg="cogmap" type="replayer" name="replayer" output="screen">
    <param name="bag" value="$(arg bag)"/>
    <param name="rate" value="$(arg rate)"/>
    <param name="start" value="$(arg start)"/>
    <param name="duration" value="$(arg duration)"/>
    <param name="topic_root" value="$(arg topic_root)"/>
    <param name="wait_for_nodes" value="$(arg wait_for_nodes)"/>
  </node>
</launch>
