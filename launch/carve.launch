<launch>
  <!-- CARVE on a camera:
       roslaunch carve_ros carve.launch image:=/camera/image_raw weights:=/path/model.safetensors rviz:=true
       A calibrated camera with lens distortion, JPEG over the network and an IMU (README "Running on
       your camera"):
       roslaunch carve_ros carve.launch image:=/camera/color/image_raw camera_info:=/camera/color/camera_info \
           intrinsics:=calibrated rectify:=true imu:=/camera/imu weights:=... -->
  <arg name="image" default="/camera/image_raw"/>
  <arg name="camera_info" default="/camera/camera_info"/>
  <arg name="metric_depth" default="/camera/depth/image_raw"/>
  <!-- estimated (the network's FoV) | calibrated (camera_info; images wait for it) | auto -->
  <arg name="intrinsics" default="estimated"/>
  <!-- raw | compressed (subscribes to <image>/compressed, JPEG/PNG decoded in the nodelet) -->
  <arg name="transport" default="raw"/>
  <arg name="depth_transport" default="raw"/>  <!-- raw | compressedDepth -->
  <!-- true: image_proc/rectify in the same manager undoes the lens distortion of camera_info
       (which must sit beside the image, as camera drivers publish it); CarveNodelet then uses the
       rectified camera (P). The metric depth is rectified too when the engine uses it. -->
  <arg name="rectify" default="false"/>
  <arg name="imu" default=""/>                  <!-- sensor_msgs/Imu topic: the map's up from it -->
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

  <!-- Rectification (image_proc's nodelets, zero copy in the same manager). image_proc takes raw
       images only: with transport:=compressed our DecompressNodelet decodes in front of it. -->
  <arg name="rectify_depth" value="$(eval rectify and (engine == 'groundtruth' or scale_mode == 'metric_depth'))"/>
  <arg name="decompress" value="$(eval rectify and transport == 'compressed')"/>
  <node if="$(arg decompress)" pkg="nodelet" type="nodelet" name="carve_decompress"
        args="load carve_ros/DecompressNodelet $(arg manager) $(arg bond)" output="screen">
    <remap from="in" to="$(arg image)"/>
    <remap from="out" to="carve_decompressed/image_raw"/>
  </node>
  <node if="$(arg rectify)" pkg="nodelet" type="nodelet" name="carve_rectify_color"
        args="load image_proc/rectify $(arg manager) $(arg bond)" output="screen">
    <param name="interpolation" value="1"/>  <!-- linear -->
    <remap from="image_mono" to="$(eval 'carve_decompressed/image_raw' if decompress else image)"/>
    <!-- image_proc reads the camera_info beside its input: beside the decoded one, ours. -->
    <remap if="$(arg decompress)" from="carve_decompressed/camera_info" to="$(arg camera_info)"/>
    <remap from="image_rect" to="carve/image_rect"/>
  </node>
  <node if="$(arg rectify_depth)" pkg="nodelet" type="nodelet" name="carve_rectify_depth"
        args="load image_proc/rectify $(arg manager) $(arg bond)" output="screen">
    <param name="interpolation" value="0"/>  <!-- nearest: depth must not blend across edges -->
    <remap from="image_mono" to="$(arg metric_depth)"/>
    <remap from="image_rect" to="carve/metric_depth_rect"/>
  </node>
  <arg name="carve_image" value="$(eval 'carve/image_rect' if rectify else image)"/>
  <arg name="carve_metric_depth" value="$(eval 'carve/metric_depth_rect' if rectify_depth else metric_depth)"/>

  <node pkg="nodelet" type="nodelet" name="carve"
        args="load carve_ros/CarveNodelet $(arg manager) $(arg bond)" output="screen">
    <rosparam command="load" file="$(arg params)"/>
    <param name="weights" value="$(arg weights)"/>
    <param name="config" value="$(arg config)"/>
    <param name="engine" value="$(arg engine)"/>
    <param name="device" value="$(arg device)"/>
    <param name="dtype" value="$(arg dtype)"/>
    <param name="scale_mode" value="$(arg scale_mode)"/>
    <param name="intrinsics" value="$(arg intrinsics)"/>
    <param name="transport" value="$(eval 'raw' if rectify else transport)"/>
    <param name="depth_transport" value="$(arg depth_transport)"/>
    <param name="rectified" value="$(arg rectify)"/>
    <param name="use_imu" value="$(eval imu != '')"/>
    <remap from="image" to="$(arg carve_image)"/>
    <remap from="camera_info" to="$(arg camera_info)"/>
    <remap from="metric_depth" to="$(arg carve_metric_depth)"/>
    <remap if="$(eval imu != '')" from="imu" to="$(arg imu)"/>
  </node>

  <node if="$(arg octomap)" pkg="nodelet" type="nodelet" name="octomap"
        args="load carve_ros/OctomapNodelet $(arg manager) $(arg bond)" output="screen">
    <rosparam command="load" file="$(arg octomap_params)"/>
  </node>

  <include if="$(arg rviz)" file="$(find carve_ros)/launch/rviz.launch"/>
</launch>
