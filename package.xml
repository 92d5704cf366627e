<?xml version="1.0"?>
<package format="3">
  <name>carve_ros</name>
  <version>0.1.0</version>
  <description>
    Live 3D mapping from a monocular camera: the CARVE feed-forward geometry network (VGGT plus an
    efficient high-resolution branch) on LibTorch, sliding windows chained into one trajectory,
    depth / PointCloud2 / TF / CameraInfo outputs and an OctoMap integrator.
  </description>
  <maintainer email="carve-ros@example.org">carve_ros maintainers</maintainer>
  <license>Apache-2.0</license>

  <buildtool_depend>catkin</buildtool_depend>

  <depend>roscpp</depend>
  <depend>nodelet</depend>
  <depend>pluginlib</depend>
  <depend>image_transport</depend>
  <depend>cv_bridge</depend>
  <depend>tf2</depend>
  <depend>tf2_ros</depend>
  <depend>tf2_eigen</depend>
  <depend>tf2_geometry_msgs</depend>
  <depend>message_filters</depend>
  <depend>diagnostic_updater</depend>
  <depend>pcl_conversions</depend>
  <depend>std_msgs</depend>
  <depend>std_srvs</depend>
  <depend>sensor_msgs</depend>
  <depend>geometry_msgs</depend>
  <depend>nav_msgs</depend>
  <depend>visualization_msgs</depend>
  <depend>diagnostic_msgs</depend>
  <depend>libpcl-all-dev</depend>
  <depend>octomap</depend>
  <depend>eigen</depend>
  <depend>libopencv-dev</depend>
  <depend>nlohmann-json-dev</depend>
  <depend>libtorch-dev</depend>

  <build_depend>message_generation</build_depend>
  <exec_depend>message_runtime</exec_depend>
  <depend>rosbag</depend>
  <depend>tf2_msgs</depend>
  <exec_depend>rviz</exec_depend>
  <exec_depend>image_proc</exec_depend>  <!-- rectify:=true loads image_proc/rectify -->

  <test_depend>rostest</test_depend>
  <test_depend>gtest</test_depend>
  <test_depend>benchmark</test_depend>  <!-- carve_bench_kernels; built only where found -->
  <test_depend>rospy</test_depend>

  <export>
    <nodelet plugin="${prefix}/nodelet_plugins.xml"/>
  </export>
</package>
