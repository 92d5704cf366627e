<library path="lib/libcarve_nodelets">
  <class name="carve_ros/CarveNodelet" type="carve_ros::CarveNodelet" base_class_type="nodelet::Nodelet">
    <description>
      Buffers camera frames into sliding windows, runs the CARVE engine on each, chains the windows
      into one trajectory and publishes depth, confidence, CameraInfo, PointCloud2, pose, path and TF.
    </description>
  </class>
  <class name="carve_ros/OctomapNodelet" type="carve_ros::OctomapNodelet" base_class_type="nodelet::Nodelet">
    <description>
      Fuses CarveNodelet's clouds into an OctoMap (octomap_server's topics, parameters and
      services, faster, throttled, and rebuildable when poses change).
    </description>
  </class>
  <class name="carve_ros/DecompressNodelet" type="carve_ros::DecompressNodelet" base_class_type="nodelet::Nodelet">
    <description>
      Decodes sensor_msgs/CompressedImage (JPEG/PNG) into rgb8 images for nodelets that take raw
      images only (image_proc/rectify with transport:=compressed).
    </description>
  </class>
</library>
