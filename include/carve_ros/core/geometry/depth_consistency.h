#pragma once

#include <cstdint>
#include <string>

#include <Eigen/Geometry>
#include <opencv2/core.hpp>

#include "carve_ros/core/geometry/pinhole_camera.h"
#include "carve_ros/core/geometry/unprojection.h"

namespace carve::geometry {

// Run-time form of the paper's L_consis: the depth head (unprojected with the predicted camera)
// and the point head should describe the same surface; pixels where they disagree are suspect.
struct DepthConsistencyConfig {
  double max_relative_error = 0.05;  // || p_depth - p_point || <= this * depth

  std::string validate() const;
};

// The per-pixel test of depthPointConsistency, for loops that do more per pixel (one pass over
// the frame instead of one per output). Throws carve::Error on an invalid config.
class DepthPointCheck {
 public:
  DepthPointCheck(const PinholeCamera& camera, const Eigen::Isometry3d& T_W_C,
                  const DepthConsistencyConfig& config);

  // Row v of the depth (CV_32FC1) and of the world points (CV_32FC3): true where the depth is
  // valid and both heads agree. NaN point-head values never agree.
  bool agrees(int u, float y, float d, const cv::Vec3f& b) const {
    if (!validDepth(d)) return false;
    const Eigen::Vector3f p_C((static_cast<float>(u) - cx_) * fx_inv_ * d, y * d, d);
    const Eigen::Vector3f p_W = R_ * p_C + t_;
    const Eigen::Vector3f diff(p_W.x() - b[0], p_W.y() - b[1], p_W.z() - b[2]);
    const float lim = tol_ * d;
    return diff.squaredNorm() <= lim * lim;
  }
  // The y factor of row v, passed to agrees().
  float rowFactor(int v) const { return (static_cast<float>(v) - cy_) * fy_inv_; }

 private:
  Eigen::Matrix3f R_;
  Eigen::Vector3f t_;
  float fx_inv_, fy_inv_, cx_, cy_, tol_;
};

// CV_8UC1, 255 where both heads agree (and the depth is valid), 0 elsewhere. depth CV_32FC1,
// world_points CV_32FC3 in frame W (same size), T_W_C the predicted pose. Throws carve::Error on
// mismatched sizes or types.
cv::Mat depthPointConsistency(const cv::Mat& depth, const PinholeCamera& camera,
                              const Eigen::Isometry3d& T_W_C, const cv::Mat& world_points_W,
                              const DepthConsistencyConfig& config);

// Throws carve::Error unless world_points_W is CV_32FC3 of the depth's size.
void checkWorldPoints(const cv::Mat& depth, const cv::Mat& world_points_W);

}  // namespace carve::geometry
