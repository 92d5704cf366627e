#include "carve_ros/core/eval/map_up.h"

#include <algorithm>
#include <cmath>
#include <string>

#include "carve_ros/core/common/error.h"
#include "carve_ros/core/geometry/gravity.h"
#include "carve_ros/core/geometry/rotation.h"
#include "carve_ros/core/geometry/up_estimator.h"

namespace carve::eval {

Eigen::Vector3d trueUp(const std::vector<cv::Mat>& depth, const geometry::PinholeCamera& camera,
                       const std::vector<Eigen::Isometry3d>& T_W_C) {
  if (depth.empty() || depth.size() != T_W_C.size()) {
    throw Error("trueUp: " + std::to_string(depth.size()) + " depth maps for " +
                std::to_string(T_W_C.size()) + " poses (expected the same number, at least 1)");
  }
  geometry::UpEstimatorConfig config;
  config.current_up_W = geometry::estimateUpFromCameras(T_W_C);
  config.pixel_stride = 1;  // callers subsample already
  config.smoothing_radius_px = 1;
  config.normal_baseline_px = 2;
  geometry::UpEstimator truth(config);
  for (std::size_t i = 0; i < depth.size(); ++i)
    truth.addKeyframe(static_cast<std::int64_t>(i), depth[i], cv::Mat(), camera, T_W_C[i]);
  return truth.estimate().up_W;
}

Eigen::Matrix3d mapOrientation(const std::vector<Eigen::Isometry3d>& T_gt_C,
                               const std::vector<Eigen::Isometry3d>& T_map_C) {
  if (T_gt_C.empty() || T_gt_C.size() != T_map_C.size()) {
    throw Error("mapOrientation: " + std::to_string(T_gt_C.size()) + " ground-truth poses for " +
                std::to_string(T_map_C.size()) + " map poses (expected the same number, >= 1)");
  }
  Eigen::Matrix3d sum = Eigen::Matrix3d::Zero();
  for (std::size_t i = 0; i < T_gt_C.size(); ++i)
    sum += T_gt_C[i].linear() * T_map_C[i].linear().transpose();
  return geometry::nearestRotation(sum);
}

double mapUpErrorDeg(const Eigen::Matrix3d& R_gt_map, const Eigen::Vector3d& up_gt) {
  const Eigen::Vector3d z = R_gt_map * Eigen::Vector3d::UnitZ();
  return std::acos(std::clamp(z.dot(up_gt.normalized()), -1.0, 1.0)) * 180.0 / M_PI;
}

}  // namespace carve::eval
