<launch>
  <!-- rviz with the shipped view: map frame, camera image, depth, cloud, TF, path, map markers. -->
  <arg name="config" default="$(find carve_ros)/config/carve.rviz"/>
  <node pkg="rviz" type="rviz" name="carve_rviz" args="-d $(arg config)" output="log"/>
</launch>
