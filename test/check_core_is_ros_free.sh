#!/bin/bash
# Fails when the ROS-free core (include/carve_ros/core, src/core) includes a ROS header.
set -u
root=${1:-$(dirname "$0")/..}
hits=$(grep -rnE '#include\s*[<"](ros/|nodelet/|pluginlib/|tf2_ros/|cv_bridge/|image_transport/|[a-z_]+_msgs/|pcl_conversions/)' \
  "$root/include/carve_ros/core" "$root/src/core" 2>/dev/null)
if [ -n "$hits" ]; then
  echo "ROS headers in the ROS-free core:"
  echo "$hits"
  exit 1
fi
echo "core is ROS-free: $(find "$root/include/carve_ros/core" "$root/src/core" -name '*.h' -o -name '*.cpp' | wc -l) files checked"
