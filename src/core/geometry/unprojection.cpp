#include "carve_ros/core/geometry/unprojection.h"

#include <cmath>
#include <sstream>

#include "carve_ros/core/common/error.h"

namespace carve::geometry {

namespace {

void checkDepth(const cv::Mat& depth, const PinholeCamera& camera, const char* who) {
  if (depth.type() != CV_32FC1 || depth.cols != camera.width || depth.rows != camera.height) {
    std::ostringstream why;
    why << who << ": expected a CV_32FC1 depth map of " << camera.width << "x" << camera.height
        << " (the camera's size), got type " << depth.type() << " of " << depth.cols << "x"
        << depth.rows;
    throw Error(why.str());
  }
}

}  // namespace

Eigen::Vector3d unprojectPixel(const PinholeCamera& camera, double u, double v, double depth) {
  return depth * camera.ray(u, v);
}

std::optional<Eigen::Vector2d> projectPoint(const PinholeCamera& camera,
                                            const Eigen::Vector3d& p_C) {
  if (!(p_C.z() > 0.0)) return std::nullopt;
  return Eigen::Vector2d(camera.fx * p_C.x() / p_C.z() + camera.cx,
                         camera.fy * p_C.y() / p_C.z() + camera.cy);
}

cv::Mat unprojectDepth(const cv::Mat& depth, const PinholeCamera& camera) {
  return unprojectDepth(depth, camera, Eigen::Isometry3d::Identity());
}

cv::Mat unprojectDepth(const cv::Mat& depth, const PinholeCamera& camera,
                       const Eigen::Isometry3d& T_W_C) {
  checkDepth(depth, camera, "unprojectDepth");
  const float nan = std::numeric_limits<float>::quiet_NaN();
  cv::Mat points(depth.size(), CV_32FC3);
  const Eigen::Matrix3d R = T_W_C.linear();
  const Eigen::Vector3d t = T_W_C.translation();
  const PixelRays rays(camera);
  for (int v = 0; v < depth.rows; ++v) {
    const float* d = depth.ptr<float>(v);
    cv::Vec3f* out = points.ptr<cv::Vec3f>(v);
    for (int u = 0; u < depth.cols; ++u) {
      if (!validDepth(d[u])) {
        out[u] = cv::Vec3f(nan, nan, nan);
        continue;
      }
      const Eigen::Vector3d p = R * rays.point(u, v, d[u]) + t;
      out[u] = cv::Vec3f(static_cast<float>(p.x()), static_cast<float>(p.y()),
                         static_cast<float>(p.z()));
    }
  }
  return points;
}

cv::Mat renderDepth(const cv::Mat& points_W, const PinholeCamera& camera,
                    const Eigen::Isometry3d& T_W_C) {
  if (points_W.type() != CV_32FC3) {
    throw Error("renderDepth: expected CV_32FC3 points, got type " +
                std::to_string(points_W.type()));
  }
  cv::Mat depth(camera.height, camera.width, CV_32FC1,
                cv::Scalar(std::numeric_limits<float>::quiet_NaN()));
  const Eigen::Isometry3d T_C_W = T_W_C.inverse();
  for (int r = 0; r < points_W.rows; ++r) {
    const cv::Vec3f* row = points_W.ptr<cv::Vec3f>(r);
    for (int c = 0; c < points_W.cols; ++c) {
      const cv::Vec3f& q = row[c];
      if (!std::isfinite(q[0]) || !std::isfinite(q[1]) || !std::isfinite(q[2])) continue;
      const Eigen::Vector3d p_C = T_C_W * Eigen::Vector3d(q[0], q[1], q[2]);
      const auto px = projectPoint(camera, p_C);
      if (!px) continue;
      const int u = static_cast<int>(std::lround((*px)[0]));
      const int v = static_cast<int>(std::lround((*px)[1]));
      if (u < 0 || v < 0 || u >= camera.width || v >= camera.height) continue;
      float& z = depth.at<float>(v, u);
      if (!(z <= static_cast<float>(p_C.z()))) z = static_cast<float>(p_C.z());
    }
  }
  return depth;
}

}  // namespace carve::geometry
