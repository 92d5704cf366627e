// libFuzzer harness: a serialized sensor_msgs/CameraInfo into fromCameraInfo, and the camera
// it accepts into the depth -> organised cloud -> core cloud path both nodelets run. A camera
// that fromCameraInfo accepts must have a finite, positive focal length and a finite principal
// point (issue 11: zero, negative or NaN intrinsics are rejected at the boundary).

#include <cmath>
#include <cstdint>
#include <string>

#include <ros/serialization.h>
#include <sensor_msgs/CameraInfo.h>

#include "carve_ros/ros/conversions.h"
#include "carve_ros/ros/map_conversions.h"
#include "fuzz_support.h"
#include "ros_wire.h"

namespace {
constexpr const char* kTarget = "ros_camera_info";
}  // namespace

extern "C" int LLVMFuzzerInitialize(int*, char***) {
  carve::fuzz::silenceCoreLog();
  return 0;
}

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  if (!carve::fuzz::cameraInfoIsFramed(data, size)) return -1;
  sensor_msgs::CameraInfo info;
  try {
    ros::serialization::IStream stream(const_cast<std::uint8_t*>(data),
                                       static_cast<std::uint32_t>(size));
    ros::serialization::deserialize(stream, info);
  } catch (const ros::serialization::StreamOverrunException&) {
    return -1;
  }
  carve::fuzz::expectOnlyCarveErrors(kTarget, [&] {
    const carve::geometry::PinholeCamera camera = carve_ros::fromCameraInfo(info);
    if (!(std::isfinite(camera.fx) && camera.fx > 0 && std::isfinite(camera.fy) && camera.fy > 0 &&
          std::isfinite(camera.cx) && std::isfinite(camera.cy))) {
      carve::fuzz::violated(kTarget, "fromCameraInfo accepted fx=" + std::to_string(camera.fx) +
                                         " fy=" + std::to_string(camera.fy) +
                                         " cx=" + std::to_string(camera.cx) +
                                         " cy=" + std::to_string(camera.cy));
    }
    // A small depth image through the accepted camera, as the nodelets use it.
    cv::Mat depth(3, 4, CV_32FC1, cv::Scalar(1.5f));
    depth.at<float>(1, 2) = 0.0f;
    const auto cloud =
        carve_ros::toOrganisedCloud(depth, cv::Mat(), cv::Mat(), camera, info.header);
    const auto points = carve_ros::fromOrganisedCloud(*cloud, 1);
    if (const std::string error = points.validate(); !error.empty()) {
      carve::fuzz::violated(kTarget, "cloud from an accepted camera: " + error);
    }
  });
  return 0;
}
