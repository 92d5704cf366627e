#pragma once

#include <array>
#include <cstdint>
#include <string>
#include <vector>

namespace carve {

// The fields of a sensor_msgs/CameraInfo without ROS types (REP 104: K and P row-major).
struct CameraInfoFields {
  std::uint32_t width = 0;
  std::uint32_t height = 0;
  std::string distortion_model;
  std::vector<double> D;
  std::array<double, 9> K{};
  std::array<double, 12> P{};
};

// Pinhole intrinsics from a checked CameraInfo, in pixels of a width x height image.
struct CameraIntrinsics {
  double fx = 0.0;
  double fy = 0.0;
  double cx = 0.0;
  double cy = 0.0;
  int width = 0;
  int height = 0;
};

// Empty when the CameraInfo gives usable intrinsics, else the first problem, naming the field:
// width and height > 0 and within kMaxImagePixels / kMaxImageAspectRatio; every entry of K, P
// and D finite; fx = K[0] and fy = K[4] > 0 (an uncalibrated camera publishes K = 0). The
// distortion model is not checked: the intrinsics are used as a pinhole camera.
std::string cameraIntrinsicsProblem(const CameraInfoFields& info);

// The intrinsics of a CameraInfo; throws carve::Error "camera_info: <problem>" unless usable.
CameraIntrinsics checkCameraIntrinsics(const CameraInfoFields& info);

}  // namespace carve
