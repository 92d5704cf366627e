#include "carve_ros/core/geometry/depth_consistency.h"

#include <cmath>
#include <sstream>

#include "carve_ros/core/common/error.h"
#include "carve_ros/core/geometry/unprojection.h"

namespace carve::geometry {

std::string DepthConsistencyConfig::validate() const {
  if (!(max_relative_error > 0.0)) {
    return "max_relative_error must be > 0, got " + std::to_string(max_relative_error);
  }
  return {};
}

cv::Mat depthPointConsistency(const cv::Mat& depth, const PinholeCamera& camera,
                              const Eigen::Isometry3d& T_W_C, const cv::Mat& world_points_W,
                              const DepthConsistencyConfig& config) {
  if (const std::string err = config.validate(); !err.empty()) {
    throw Error("DepthConsistencyConfig: " + err);
  }
  if (world_points_W.type() != CV_32FC3 || world_points_W.size() != depth.size()) {
    std::ostringstream why;
    why << "depthPointConsistency: expected CV_32FC3 world points of " << depth.cols << "x"
        << depth.rows << " (the depth's size), got type " << world_points_W.type() << " of "
        << world_points_W.cols << "x" << world_points_W.rows;
    throw Error(why.str());
  }
  // One pass, no intermediate point map: this runs on every output frame.
  const Eigen::Matrix3f R = T_W_C.linear().cast<float>();
  const Eigen::Vector3f t = T_W_C.translation().cast<float>();
  const float fx_inv = static_cast<float>(1.0 / camera.fx);
  const float fy_inv = static_cast<float>(1.0 / camera.fy);
  const float cx = static_cast<float>(camera.cx);
  const float cy = static_cast<float>(camera.cy);
  cv::Mat mask(depth.size(), CV_8UC1, cv::Scalar(0));
  const float tol = static_cast<float>(config.max_relative_error);
  for (int v = 0; v < depth.rows; ++v) {
    const float* d = depth.ptr<float>(v);
    const cv::Vec3f* b = world_points_W.ptr<cv::Vec3f>(v);
    std::uint8_t* m = mask.ptr<std::uint8_t>(v);
    const float y = (static_cast<float>(v) - cy) * fy_inv;
    for (int u = 0; u < depth.cols; ++u) {
      if (!validDepth(d[u])) continue;
      const Eigen::Vector3f p_C((static_cast<float>(u) - cx) * fx_inv * d[u], y * d[u], d[u]);
      const Eigen::Vector3f p_W = R * p_C + t;
      const Eigen::Vector3f diff(p_W.x() - b[u][0], p_W.y() - b[u][1], p_W.z() - b[u][2]);
      const float lim = tol * d[u];
      if (diff.squaredNorm() <= lim * lim) m[u] = 255;  // NaN point-head values fail here
    }
  }
  return mask;
}

}  // namespace carve::geometry
