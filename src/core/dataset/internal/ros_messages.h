#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include <Eigen/Geometry>
#include <opencv2/core.hpp>

namespace carve::dataset::internal {

// ROS 1 wire-format decoding of the few messages the bag reader needs. Each throws
// carve::Error naming `where` when the bytes do not fit the message.

struct RosHeader {
  std::int64_t stamp_ns = 0;
  std::string frame_id;
};

// sensor_msgs/Image: rgb8/bgr8/rgba8/bgra8 -> CV_8UC3 RGB, mono8/8UC1 -> CV_8UC1,
// 16UC1/mono16 -> CV_16UC1, 32FC1 -> CV_32FC1 (the Mat owns its data; host byte order, so
// big-endian data is swapped). The fields are checked by carve::checkImageLayout (the same
// validator as the ROS boundary) before the pixels are touched; padded rows and data longer
// than step * height are fine. Throws carve::Error "<where>: image ..." naming the bad field.
struct RosImage {
  RosHeader header;
  std::string encoding;
  cv::Mat image;
};
RosImage decodeImage(const std::vector<std::uint8_t>& bytes, const std::string& where);
// Only the header (cheap; used to index a bag).
RosHeader decodeHeaderOnly(const std::uint8_t* data, std::size_t size, const std::string& where);

// sensor_msgs/CameraInfo. Throws carve::Error when the bytes do not fit the message; unusable
// intrinsics (carve::cameraIntrinsicsProblem: zero sizes, non-finite K/P/D, fx or fy <= 0) do
// not throw, since bags of uncalibrated cameras are common: `intrinsics_problem` then says why
// and K is all zero, the CameraInfo convention for an uncalibrated camera.
struct RosCameraInfo {
  RosHeader header;
  int width = 0;
  int height = 0;
  double K[9] = {0};
  std::string intrinsics_problem;  // empty when K, width and height are usable
};
RosCameraInfo decodeCameraInfo(const std::uint8_t* data, std::size_t size,
                               const std::string& where);

struct RosTransform {
  RosHeader header;  // frame_id = parent
  std::string child_frame_id;
  Eigen::Isometry3d T_parent_child = Eigen::Isometry3d::Identity();
};
std::vector<RosTransform> decodeTfMessage(const std::uint8_t* data, std::size_t size,
                                          const std::string& where);

}  // namespace carve::dataset::internal
