#include "carve_ros/core/loop/depth_agreement.h"

#include <cmath>
#include <sstream>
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

std::string DepthAgreementConfig::validate() const {
  std::ostringstream out;
  if (!(tolerance > 0.0 && tolerance < 1.0))
    out << "tolerance must be in (0, 1), got " << tolerance << "; ";
  if (pixel_stride < 1) out << "pixel_stride must be >= 1, got " << pixel_stride << "; ";
  return out.str();
}

DepthAgreement measureDepthAgreement(const cv::Mat& depth_a,
                                     const geometry::PinholeCamera& camera_a,
                                     const cv::Mat& depth_b,
                                     const geometry::PinholeCamera& camera_b,
                                     const geometry::Sim3& S_a_b,
                                     const DepthAgreementConfig& config) {
  checkMap(depth_a, camera_a, "a");
  checkMap(depth_b, camera_b, "b");
  if (const std::string problem = config.validate(); !problem.empty())
    throw Error("measureDepthAgreement: " + problem);
  const Eigen::Matrix3d sR = S_a_b.scale * S_a_b.R;
  const geometry::PixelRays rays_b(camera_b);
  DepthAgreement out;
  geometry::forEachValidPixel(depth_b, config.pixel_stride, [&](int u, int v, float d) {
    ++out.samples;
    const Eigen::Vector3d p = sR * rays_b.point(u, v, d) + S_a_b.t;  // in a's camera
    const auto pixel = geometry::projectPoint(camera_a, p);
    if (!pixel) return;
    const int iu = static_cast<int>(std::lround(pixel->x()));
    const int iv = static_cast<int>(std::lround(pixel->y()));
    if (iu < 0 || iv < 0 || iu >= depth_a.cols || iv >= depth_a.rows) return;
    const float da = depth_a.at<float>(iv, iu);
    if (!geometry::validDepth(da)) return;
    ++out.covisible;
    const double relative = (p.z() - da) / da;
    if (std::abs(relative) <= config.tolerance)
      ++out.agreeing;
    else if (relative < -config.tolerance)
      ++out.in_front;
  });
  return out;
}

}  // namespace carve::loop
