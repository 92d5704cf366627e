#include "carve_ros/core/loop/depth_agreement.h"

#include <cmath>
#include <string>

#include "carve_ros/core/common/error.h"
#include "carve_ros/core/geometry/unprojection.h"

namespace carve::loop {
namespace {

void checkMap(const cv::Mat& depth, const geometry::PinholeCamera& camera, const char* which) {
  if (!camera.valid())
    throw Error(std::string("measureDepthAgreement: camera_") + which + " is not a valid pinhole");
  if (depth.type() != CV_32FC1 || depth.cols != camera.width || depth.rows != camera.height)
    throw Error(std::string("measureDepthAgreement: depth_") + which +
                " must be CV_32FC1 of its camera's size " + std::to_string(camera.width) + "x" +
                std::to_string(camera.height) + ", got " + std::to_string(depth.cols) + "x" +
                std::to_string(depth.rows) + " of type " + std::to_string(depth.type()));
}

}  // namespace

DepthAgreement measureDepthAgreement(const cv::Mat& depth_a,
                                     const geometry::PinholeCamera& camera_a,
                                     const cv::Mat& depth_b,
                                     const geometry::PinholeCamera& camera_b,
                                     const geometry::Sim3& S_a_b,
                                     const DepthAgreementConfig& config) {
  checkMap(depth_a, camera_a, "a");
  checkMap(depth_b, camera_b, "b");
  if (!(config.tolerance > 0.0 && config.tolerance < 1.0) || config.pixel_stride < 1)
    throw Error("measureDepthAgreement: tolerance must be in (0, 1) and pixel_stride >= 1, got " +
                std::to_string(config.tolerance) + " and " + std::to_string(config.pixel_stride));
  const Eigen::Matrix3d sR = S_a_b.scale * S_a_b.R;
  DepthAgreement out;
  for (int v = 0; v < depth_b.rows; v += config.pixel_stride) {
    const float* row = depth_b.ptr<float>(v);
    for (int u = 0; u < depth_b.cols; u += config.pixel_stride) {
      const float d = row[u];
      if (!geometry::validDepth(d)) continue;
      ++out.samples;
      const Eigen::Vector3d p = sR * (camera_b.ray(u, v) * d) + S_a_b.t;
      if (!(p.z() > 0.0)) continue;
      const double ua = camera_a.fx * p.x() / p.z() + camera_a.cx;
      const double va = camera_a.fy * p.y() / p.z() + camera_a.cy;
      const int iu = static_cast<int>(std::lround(ua)), iv = static_cast<int>(std::lround(va));
      if (iu < 0 || iv < 0 || iu >= depth_a.cols || iv >= depth_a.rows) continue;
      const float da = depth_a.at<float>(iv, iu);
      if (!geometry::validDepth(da)) continue;
      ++out.covisible;
      const double relative = (p.z() - da) / da;
      if (std::abs(relative) <= config.tolerance)
        ++out.agreeing;
      else if (relative < -config.tolerance)
        ++out.in_front;
    }
  }
  return out;
}

}  // namespace carve::loop
