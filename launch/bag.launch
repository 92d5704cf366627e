<launch>
  <!-- Replays a bag with its clock and runs the pipeline on it:
       roslaunch carve_ros bag.launch bag:=/path/run.bag image:=/camera/rgb/image_raw [engine:=groundtruth] -->
  <arg name="bag"/>
  <arg name="image" default="/camera/rgb/image_raw"/>
  <arg name="camera_info" default="/camera/rgb/camera_info"/>
  <arg name="metric_depth" default="/camera/depth/image_raw"/>
  <arg name="weights" default=""/>
  <arg name="config" default=""/>
  <arg name="engine" default="network"/>
  <arg name="device" default="cpu"/>
  <arg name="dtype" default="fp32"/>
  <arg name="scale_mode" default="none"/>
  <arg name="intrinsics" default="estimated"/>  <!-- estimated | calibrated | auto -->
  <arg name="transport" default="raw"/>         <!-- raw | compressed (<image>/compressed) -->
  <arg name="depth_transport" default="raw"/>   <!-- raw | compressedDepth -->
  <arg name="rectify" default="false"/>         <!-- image_proc/rectify before CarveNodelet -->
  <arg name="imu" default=""/>                  <!-- sensor_msgs/Imu topic in the bag -->
  <arg name="rate" default="1.0"/>
  <arg name="delay" default="3.0"/>     <!-- seconds for the nodelets to load before playing -->
  <arg name="loop" default="false"/>
  <!-- false: the pipeline only; the caller plays the bag with its clock (a test that makes it) -->
  <arg name="play" default="true"/>
  <arg name="octomap" default="true"/>
  <arg name="rviz" default="false"/>
  <arg name="params" default="$(find carve_ros)/config/carve.yaml"/>

  <param name="use_sim_time" value="true"/>

  <include file="$(find carve_ros)/launch/carve.launch">
    <arg name="image" value="$(arg image)"/>
    <arg name="camera_info" value="$(arg camera_info)"/>
    <arg name="metric_depth" value="$(arg metric_depth)"/>
    <arg name="weights" value="$(arg weights)"/>
    <arg name="config" value="$(arg config)"/>
    <arg name="engine" value="$(arg engine)"/>
    <arg name="device" value="$(arg device)"/>
    <arg name="dtype" value="$(arg dtype)"/>
    <arg name="scale_mode" value="$(arg scale_mode)"/>
    <arg name="intrinsics" value="$(arg intrinsics)"/>
    <arg name="transport" value="$(arg transport)"/>
    <arg name="depth_transport" value="$(arg depth_transport)"/>
    <arg name="rectify" value="$(arg rectify)"/>
    <arg name="imu" value="$(arg imu)"/>
    <arg name="octomap" value="$(arg octomap)"/>
    <arg name="rviz" value="$(arg rviz)"/>
    <arg name="params" value="$(arg params)"/>
  </include>

  <group if="$(arg play)">
    <node unless="$(arg loop)" pkg="rosbag" type="play" name="player" output="screen"
          args="--clock --delay=$(arg delay) --rate=$(arg rate) $(arg bag)"/>
    <node if="$(arg loop)" pkg="rosbag" type="play" name="player" output="screen"
          args="--clock --loop --delay=$(arg delay) --rate=$(arg rate) $(arg bag)"/>
  </group>
</launch>
