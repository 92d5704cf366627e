#include "carve_ros/core/geometry/surface_normals.h"

#include <cmath>

#include "carve_ros/core/common/error.h"
#include "carve_ros/core/geometry/unprojection.h"

namespace carve::geometry {

std::vector<Eigen::Vector3d> surfaceNormals(const cv::Mat& depth, const PinholeCamera& camera,
                                            const Eigen::Isometry3d& T_W_C, int stride,
                                            double max_relative_jump) {
  if (depth.type() != CV_32FC1 || depth.cols != camera.width || depth.rows != camera.height) {
    throw Error("surfaceNormals: depth must be CV_32FC1 of the camera's size " +
                std::to_string(camera.width) + "x" + std::to_string(camera.height));
  }
  if (stride < 1) throw Error("surfaceNormals: stride must be >= 1");
  std::vector<Eigen::Vector3d> normals;
  const Eigen::Matrix3d R_W_C = T_W_C.rotation();
  auto point = [&](int u, int v) { return unprojectPixel(camera, u, v, depth.at<float>(v, u)); };
  for (int v = stride; v + stride < depth.rows; v += stride) {
    for (int u = stride; u + stride < depth.cols; u += stride) {
      const float d = depth.at<float>(v, u);
      const float neighbours[4] = {depth.at<float>(v, u - stride), depth.at<float>(v, u + stride),
                                   depth.at<float>(v - stride, u), depth.at<float>(v + stride, u)};
      bool usable = validDepth(d);
      for (const float n : neighbours) {
        usable = usable && validDepth(n) && std::abs(n - d) <= max_relative_jump * d * stride;
      }
      if (!usable) continue;
      const Eigen::Vector3d du = point(u + stride, v) - point(u - stride, v);
      const Eigen::Vector3d dv = point(u, v + stride) - point(u, v - stride);
      Eigen::Vector3d n = du.cross(dv);
      if (n.norm() < 1e-12) continue;
      n.normalize();
      if (n.dot(point(u, v)) > 0) n = -n;  // face the camera
      normals.push_back(R_W_C * n);
    }
  }
  return normals;
}

}  // namespace carve::geometry
