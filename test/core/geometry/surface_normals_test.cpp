#include "carve_ros/core/geometry/surface_normals.h"

#include <cmath>
#include <limits>

#include <gtest/gtest.h>

#include "carve_ros/core/common/error.h"

namespace carve::geometry {
namespace {

TEST(SurfaceNormals, PlaneNormalsFaceTheCameraInTheWorldFrame) {
  const PinholeCamera cam{100.0, 100.0, 80.0, 60.0, 160, 120};
  // The plane n.p = d in the camera frame, n tilted towards the camera.
  const Eigen::Vector3d n = Eigen::Vector3d(0.3, -0.4, -1.0).normalized();
  const double d = -2.0;
  cv::Mat depth(cam.height, cam.width, CV_32FC1);
  for (int v = 0; v < cam.height; ++v) {
    for (int u = 0; u < cam.width; ++u) {
      const Eigen::Vector3d r = cam.ray(u, v);  // z = 1
      depth.at<float>(v, u) = static_cast<float>(d / n.dot(r));
    }
  }
  depth.at<float>(60, 80) = std::numeric_limits<float>::quiet_NaN();  // a hole
  Eigen::Isometry3d T_W_C = Eigen::Isometry3d::Identity();
  T_W_C.linear() = Eigen::AngleAxisd(0.7, Eigen::Vector3d(1, 2, 3).normalized()).matrix();
  T_W_C.translation() = Eigen::Vector3d(1, -1, 0.5);
  const auto normals = surfaceNormals(depth, cam, T_W_C, 4);
  ASSERT_GT(normals.size(), 900u);
  EXPECT_EQ(normals.size(), 38u * 28u - 5u);  // the hole and the four samples next to it: none
  const Eigen::Vector3d expected = T_W_C.linear() * n;
  for (const auto& m : normals) ASSERT_GT(m.dot(expected), 1.0 - 1e-6);
}

TEST(SurfaceNormals, DepthEdgesGiveNoNormalAndBadInputIsNamed) {
  const PinholeCamera cam{50.0, 50.0, 20.0, 20.0, 40, 40};
  cv::Mat depth(40, 40, CV_32FC1, cv::Scalar(2.0f));
  depth(cv::Rect(20, 0, 20, 40)).setTo(4.0f);  // a step: no normal straddles it
  const auto normals = surfaceNormals(depth, cam, Eigen::Isometry3d::Identity(), 2);
  for (const auto& m : normals) EXPECT_GT(-m.z(), 1.0 - 1e-9);  // both halves face the camera
  EXPECT_EQ(normals.size(), 16u * 18u);  // 18 x 18 samples but columns 18 and 20 (the step)
  EXPECT_THROW(surfaceNormals(cv::Mat(40, 40, CV_64FC1), cam, Eigen::Isometry3d::Identity()),
               Error);
  EXPECT_THROW(surfaceNormals(depth, cam, Eigen::Isometry3d::Identity(), 0), Error);
}

}  // namespace
}  // namespace carve::geometry
