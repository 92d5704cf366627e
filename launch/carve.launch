<launch>
  <!-- CARVE on a camera:
       roslaunch carve_ros carve.launch image:=/camera/image_raw weights:=/path/model.safetensors rviz:=true -->
  <arg name="image" default="/camera/image_raw"/>
  <arg name="camera_info" default="/camera/camera_info"/>
  <arg name="metric_depth" default="/camera/depth/image_raw"/>
  <arg name="weights" default=""/>
  <arg name="config" default=""/>
  <arg name="engine" default="network"/>       <!-- network | groundtruth -->
  <arg name="device" default="cpu"/>
  <arg name="dtype" default="fp32"/>
  <arg name="scale_mode" default="none"/>     <!-- none | fixed | metric_depth | external_trajectory -->
  <arg name="octomap" default="true"/>         <!-- run the OctomapNodelet in the same manager -->
  <arg name="rviz" default="false"/>
  <arg name="manager" default="carve_manager"/>
  <arg name="start_manager" default="true"/>
  <arg name="params" default="$(find carve_ros)/config/carve.yaml"/>
  <arg name="octomap_params" default="$(find carve_ros)/config/octomap.yaml"/>
  <!-- No bond: with use_sim_time a bond times out when the clock starts and unloads the nodelet. -->
  <arg name="bond" default="--no-bond"/>

  <node if="$(arg start_manager)" pkg="nodelet" type="nodelet" name="$(arg manager)"
        args="manager" output="screen"/>

  <node pkg="nodelet" type="nodelet" name="carve"
        args="load carve_ros/CarveNodelet $(arg manager) $(arg bond)" output="screen">
    <rosparam command="load" file="$(arg params)"/>
    <param name="weights" value="$(arg weights)"/>
    <param name="config" value="$(arg config)"/>
    <param name="engine" value="$(arg engine)"/>
    <param name="device" value="$(arg device)"/>
    <param name="dtype" value="$(arg dtype)"/>
    <param name="scale_mode" value="$(arg scale_mode)"/>
    <remap from="image" to="$(arg image)"/>
    <remap from="camera_info" to="$(arg camera_info)"/>
    <remap from="metric_depth" to="$(arg metric_depth)"/>
  </node>

  <node if="$(arg octomap)" pkg="nodelet" type="nodelet" name="octomap"
        args="load carve_ros/OctomapNodelet $(arg manager) $(arg bond)" output="screen">
    <rosparam command="load" file="$(arg octomap_params)"/>
  </node>

  <include if="$(arg rviz)" file="$(find carve_ros)/launch/rviz.launch"/>
</launch>
