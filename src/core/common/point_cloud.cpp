#include "carve_ros/core/common/point_cloud.h"

#include <sstream>

namespace carve {

void PointCloud::reserve(std::size_t n) {
  points.reserve(n);
  colors.reserve(n);
  confidence.reserve(n);
}

void PointCloud::clear() {
  points.clear();
  colors.clear();
  confidence.clear();
}

std::string PointCloud::validate() const {
  std::ostringstream error;
  if (!colors.empty() && colors.size() != points.size()) {
    error << "colors has " << colors.size() << " entries, expected " << points.size()
          << " (one per point) or none";
  } else if (!confidence.empty() && confidence.size() != points.size()) {
    error << "confidence has " << confidence.size() << " entries, expected " << points.size()
          << " (one per point) or none";
  }
  return error.str();
}

PointCloud PointCloud::transformed(const Eigen::Isometry3d& T_B_A) const {
  PointCloud out;
  out.colors = colors;
  out.confidence = confidence;
  out.points.resize(points.size());
  const Eigen::Matrix3f R = T_B_A.linear().cast<float>();
  const Eigen::Vector3f t = T_B_A.translation().cast<float>();
  for (std::size_t i = 0; i < points.size(); ++i) out.points[i] = R * points[i] + t;
  return out;
}

}  // namespace carve
