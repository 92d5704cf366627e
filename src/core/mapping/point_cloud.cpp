#include "carve_ros/core/mapping/point_cloud.h"

#include "carve_ros/core/common/error.h"
#include "carve_ros/core/geometry/unprojection.h"

namespace carve::mapping {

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
  const std::size_t cells =
      static_cast<std::size_t>(depth.rows / stride_px + 1) * (depth.cols / stride_px + 1);
  cloud.points.reserve(cells);
  if (!rgb.empty()) cloud.colors.reserve(cells);
  const geometry::PixelRays rays(camera, depth.cols, depth.rows);
  geometry::forEachValidPixel(depth, stride_px, [&](int u, int v, float z_m) {
    cloud.points.emplace_back(static_cast<float>(rays.x[u]) * z_m,
                              static_cast<float>(rays.y[v]) * z_m, z_m);
    if (!rgb.empty()) {
      const cv::Vec3b& c = rgb.ptr<cv::Vec3b>(v)[u];
      cloud.colors.push_back({c[0], c[1], c[2]});
    }
  });
  return cloud;
}

}  // namespace carve::mapping
