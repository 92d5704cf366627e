#pragma once

#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <opencv2/core.hpp>

#include "carve_ros/core/geometry/pinhole_camera.h"

namespace carve::mapping {

using Rgb = std::array<std::uint8_t, 3>;

// An unorganised cloud in one frame (the name of the variable says which: points_W, cloud_C).
// `colors` and `confidence` are optional: empty, or one entry per point.
struct PointCloud {
  std::vector<Eigen::Vector3f> points;
  std::vector<Rgb> colors;
  std::vector<float> confidence;

  std::size_t size() const { return points.size(); }
  bool empty() const { return points.empty(); }
  bool hasColors() const { return !colors.empty(); }
  bool hasConfidence() const { return !confidence.empty(); }
  void reserve(std::size_t n);
  void clear();

  // Empty when consistent, else what is wrong ("colors has 3 entries, expected 5 (one per point)").
  std::string validate() const;

  // The cloud mapped by T_B_A (this cloud is in frame A, the result in frame B).
  PointCloud transformed(const Eigen::Isometry3d& T_B_A) const;
};

// Unprojects a depth image (CV_32FC1 metres, NaN/0/inf invalid, or CV_16UC1 millimetres, 0 and
// 65535 invalid) into the camera frame; `rgb` (CV_8UC3, same size) adds colours when not empty.
// Every `stride_px`-th pixel in each direction is used (geometry::forEachValidPixel with
// geometry::PixelRays). Throws carve::Error on a bad image.
PointCloud depthToPointCloud(const cv::Mat& depth, const geometry::PinholeCamera& camera,
                             const cv::Mat& rgb = cv::Mat(), int stride_px = 1);

}  // namespace carve::mapping
