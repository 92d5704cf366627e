#include "carve_ros/core/geometry/depth_consistency.h"

#include <cmath>
#include <sstream>

#include "carve_ros/core/common/error.h"

namespace carve::geometry {

std::string DepthConsistencyConfig::validate() const {
  if (!(max_relative_error > 0.0)) {
    return "max_relative_error must be > 0, got " + std::to_string(max_relative_error);
  }
  return {};
}

DepthPointCheck::DepthPointCheck(const PinholeCamera& camera, const Eigen::Isometry3d& T_W_C,
                                 const DepthConsistencyConfig& config)
    : R_(T_W_C.linear().cast<float>()),
      t_(T_W_C.translation().cast<float>()),
      fx_inv_(static_cast<float>(1.0 / camera.fx)),
      fy_inv_(static_cast<float>(1.0 / camera.fy)),
      cx_(static_cast<float>(camera.cx)),
      cy_(static_cast<float>(camera.cy)),
      tol_(static_cast<float>(config.max_relative_error)) {
  if (const std::string err = config.validate(); !err.empty()) {
    throw Error("DepthConsistencyConfig: " + err);
  }
}

void checkWorldPoints(const cv::Mat& depth, const cv::Mat& world_points_W) {
  if (world_points_W.type() != CV_32FC3 || world_points_W.size() != depth.size()) {
    std::ostringstream why;
    why << "depthPointConsistency: expected CV_32FC3 world points of " << depth.cols << "x"
        << depth.rows << " (the depth's size), got type " << world_points_W.type() << " of "
        << world_points_W.cols << "x" << world_points_W.rows;
    throw Error(why.str());
  }
}

cv::Mat depthPointConsistency(const cv::Mat& depth, const PinholeCamera& camera,
                              const Eigen::Isometry3d& T_W_C, const cv::Mat& world_points_W,
                              const DepthConsistencyConfig& config) {
  const DepthPointCheck check(camera, T_W_C, config);
  checkWorldPoints(depth, world_points_W);
  // One pass, no intermediate point map: this runs on every output frame.
  cv::Mat mask(depth.size(), CV_8UC1);
  for (int v = 0; v < depth.rows; ++v) {
    const float* d = depth.ptr<float>(v);
    const cv::Vec3f* b = world_points_W.ptr<cv::Vec3f>(v);
    std::uint8_t* m = mask.ptr<std::uint8_t>(v);
    const float y = check.rowFactor(v);
    for (int u = 0; u < depth.cols; ++u) m[u] = check.agrees(u, y, d[u], b[u]) ? 255 : 0;
  }
  return mask;
}

}  // namespace carve::geometry
