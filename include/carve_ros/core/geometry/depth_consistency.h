#pragma once

#include <string>

#include <Eigen/Geometry>
#include <opencv2/core.hpp>

#include "carve_ros/core/geometry/pinhole_camera.h"

namespace carve::geometry {

// Run-time form of the paper's L_consis: the depth head (unprojected with the predicted camera)
// and the point head should describe the same surface; pixels where they disagree are suspect.
struct DepthConsistencyConfig {
  double max_relative_error = 0.05;  // || p_depth - p_point || <= this * depth

  std::string validate() const;
};

// CV_8UC1, 255 where both heads agree (and the depth is valid), 0 elsewhere. depth CV_32FC1,
// world_points CV_32FC3 in frame W (same size), T_W_C the predicted pose. Throws carve::Error on
// mismatched sizes or types.
cv::Mat depthPointConsistency(const cv::Mat& depth, const PinholeCamera& camera,
                              const Eigen::Isometry3d& T_W_C, const cv::Mat& world_points_W,
                              const DepthConsistencyConfig& config);

}  // namespace carve::geometry
