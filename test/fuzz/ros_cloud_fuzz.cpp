// libFuzzer harness: a serialized sensor_msgs/PointCloud2 into the validator
// (checkPointCloudLayout) and fromOrganisedCloud, the OctomapNodelet's cloud callback
// conversion. The first input byte picks the ~point_stride (1..8); the rest is the message. An
// accepted layout must keep every used field of every point inside the data; the result must be
// a consistent core cloud with no more points than the message has.

#include <algorithm>
#include <cstdint>
#include <string>

#include <ros/serialization.h>
#include <sensor_msgs/PointCloud2.h>

#include "carve_ros/core/common/point_cloud_layout.h"
#include "carve_ros/ros/map_conversions.h"
#include "fuzz_support.h"
#include "ros_wire.h"

namespace {
constexpr const char* kTarget = "ros_cloud";
}  // namespace

extern "C" int LLVMFuzzerInitialize(int*, char***) {
  carve::fuzz::silenceCoreLog();
  return 0;
}

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  if (size < 1) return -1;
  const int stride = 1 + data[0] % 8;
  ++data;
  --size;
  if (!carve::fuzz::pointCloud2IsFramed(data, size)) return -1;
  sensor_msgs::PointCloud2 cloud;
  try {
    ros::serialization::IStream stream(const_cast<std::uint8_t*>(data),
                                       static_cast<std::uint32_t>(size));
    ros::serialization::deserialize(stream, cloud);
  } catch (const ros::serialization::StreamOverrunException&) {
    return -1;
  }
  carve::fuzz::expectOnlyCarveErrors(kTarget, [&] {
    const carve::PointCloudLayout layout = carve_ros::checkCloudMessage(cloud);
    if (layout.width == 0 || layout.height == 0) return;
    std::size_t last_field_end = std::max({layout.x, layout.y, layout.z}) + 4;
    if (layout.rgb) last_field_end = std::max(last_field_end, *layout.rgb + 4);
    if (layout.confidence) last_field_end = std::max(last_field_end, *layout.confidence + 4);
    const std::uint64_t end =
        static_cast<std::uint64_t>(layout.pointOffset(layout.width - 1, layout.height - 1)) +
        last_field_end;
    if (last_field_end > layout.point_step || end > cloud.data.size() ||
        layout.width != cloud.width || layout.height != cloud.height) {
      carve::fuzz::violated(kTarget,
                            "checkPointCloudLayout accepted a cloud whose last point "
                            "ends at byte " +
                                std::to_string(end) + " of " + std::to_string(cloud.data.size()));
    }
  });
  carve::fuzz::expectOnlyCarveErrors(kTarget, [&] {
    const auto points = carve_ros::fromOrganisedCloud(cloud, stride);
    if (const std::string error = points.validate(); !error.empty()) {
      carve::fuzz::violated(kTarget, "fromOrganisedCloud returned an inconsistent cloud: " + error);
    }
    const std::uint64_t cells = static_cast<std::uint64_t>(cloud.width) * cloud.height;
    if (points.size() > cells) {
      carve::fuzz::violated(kTarget, "fromOrganisedCloud returned " +
                                         std::to_string(points.size()) + " points from a " +
                                         std::to_string(cloud.width) + "x" +
                                         std::to_string(cloud.height) + " cloud");
    }
  });
  return 0;
}
