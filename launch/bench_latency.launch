<launch>
  <!-- The nodelet latency benchmark (scripts/carve bench nodelet): bag.launch with the
       ground-truth engine, plus a probe that times image in -> outputs out for every window.
       roslaunch carve_ros bench_latency.launch bag:=/path/run.bag [octomap:=false] -->
  <arg name="bag"/>
  <arg name="image" default="/camera/rgb/image_raw"/>
  <arg name="camera_info" default="/camera/rgb/camera_info"/>
  <arg name="metric_depth" default="/camera/depth/image_raw"/>
  <arg name="octomap" default="true"/>
  <arg name="clouds" default="true"/>     <!-- false: no cloud subscriber, so no clouds are built -->
  <arg name="rate" default="1.0"/>
  <arg name="out" default=""/>
  <arg name="params" default="$(find carve_ros)/config/carve.yaml"/>

  <include file="$(find carve_ros)/launch/bag.launch">
    <arg name="bag" value="$(arg bag)"/>
    <arg name="image" value="$(arg image)"/>
    <arg name="camera_info" value="$(arg camera_info)"/>
    <arg name="metric_depth" value="$(arg metric_depth)"/>
    <arg name="engine" value="groundtruth"/>
    <arg name="octomap" value="$(arg octomap)"/>
    <arg name="rate" value="$(arg rate)"/>
    <arg name="delay" value="4.0"/>
    <arg name="params" value="$(arg params)"/>
  </include>

  <node pkg="carve_ros" type="carve_latency_probe" name="latency_probe" output="screen"
        required="true">
    <remap from="image" to="$(arg image)"/>
    <param name="out" value="$(arg out)"/>
    <param name="clouds" value="$(arg clouds)"/>
  </node>
</launch>
