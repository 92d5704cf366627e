#include "carve_ros/core/mapping/point_cloud.h"

#include <cmath>
#include <limits>
#include <sstream>

#include "carve_ros/core/common/error.h"

namespace carve::mapping {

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

PointCloud depthToPointCloud(const cv::Mat& depth, const geometry::PinholeCamera& camera,
                             const cv::Mat& rgb, int stride_px) {
  if (depth.empty()) throw Error("depthToPointCloud: depth image is empty");
  if (depth.type() != CV_32FC1 && depth.type() != CV_16UC1) {
    throw Error("depthToPointCloud: depth image type " + std::to_string(depth.type()) +
                ", expected CV_32FC1 (metres) or CV_16UC1 (millimetres)");
  }
  if (!camera.valid()) throw Error("depthToPointCloud: camera intrinsics are not valid");
  if (!rgb.empty() && (rgb.type() != CV_8UC3 || rgb.size() != depth.size())) {
    throw Error("depthToPointCloud: rgb must be CV_8UC3 of the depth image's size");
  }
  if (stride_px < 1) throw Error("depthToPointCloud: stride_px must be >= 1");
  PointCloud cloud;
  cloud.reserve(static_cast<std::size_t>(depth.rows / stride_px + 1) *
                (depth.cols / stride_px + 1));
  const bool millimetres = depth.type() == CV_16UC1;
  for (int v = 0; v < depth.rows; v += stride_px) {
    for (int u = 0; u < depth.cols; u += stride_px) {
      float z_m = 0.0f;
      if (millimetres) {
        const std::uint16_t raw = depth.at<std::uint16_t>(v, u);
        if (raw == 0 || raw == std::numeric_limits<std::uint16_t>::max()) continue;
        z_m = 0.001f * raw;
      } else {
        z_m = depth.at<float>(v, u);
        if (!std::isfinite(z_m) || z_m <= 0.0f) continue;
      }
      cloud.points.emplace_back(static_cast<float>((u - camera.cx) / camera.fx) * z_m,
                                static_cast<float>((v - camera.cy) / camera.fy) * z_m, z_m);
      if (!rgb.empty()) {
        const cv::Vec3b& c = rgb.at<cv::Vec3b>(v, u);
        cloud.colors.push_back({c[0], c[1], c[2]});
      }
    }
  }
  return cloud;
}

}  // namespace carve::mapping
