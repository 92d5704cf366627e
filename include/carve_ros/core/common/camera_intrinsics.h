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

// Which matrix of a CameraInfo describes the images that come with it: K for raw images (the
// distortion D still applies), P for images rectified by image_proc (REP 104: the rectified
// image's camera is P's left 3x3; D no longer applies).
enum class CameraMatrix { kK, kP };

// Empty when the CameraInfo gives usable intrinsics, else the first problem, naming the field:
// width and height > 0 and within kMaxImagePixels / kMaxImageAspectRatio; every entry of K, P
// and D finite; fx and fy of the chosen matrix > 0 (an uncalibrated camera publishes K = 0).
// The distortion model is not checked here: see distortionDescription().
std::string cameraIntrinsicsProblem(const CameraInfoFields& info,
                                    CameraMatrix matrix = CameraMatrix::kK);

// The intrinsics of a CameraInfo; throws carve::Error "camera_info: <problem>" unless usable.
CameraIntrinsics checkCameraIntrinsics(const CameraInfoFields& info,
                                       CameraMatrix matrix = CameraMatrix::kK);

// Empty when the images are undistorted as they are (D empty or all zero), else e.g.
// "plumb_bob distortion D = [-0.25, 0.08, 0, 0, 0]" for the warning that raw distorted images
// are being used as a pinhole camera.
std::string distortionDescription(const CameraInfoFields& info);

// plumb_bob, rational_polynomial and equidistant: the models image_geometry (and so
// image_proc/rectify) can undo in this ROS version.
bool rectifiableDistortionModel(const std::string& model);

}  // namespace carve
