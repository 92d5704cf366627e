#include "carve_ros/core/geometry/unprojection.h"

#include <cmath>
#include <random>

#include <gtest/gtest.h>

#include "carve_ros/core/common/error.h"
#include "carve_ros/core/geometry/depth_consistency.h"
#include "carve_ros/core/geometry/rotation.h"

namespace carve::geometry {
namespace {

PinholeCamera testCamera(int w, int h) {
  return PinholeCamera{0.9 * w, 0.9 * w, 0.5 * w - 0.3, 0.5 * h + 0.7, w, h};
}

cv::Mat slantedPlaneDepth(const PinholeCamera& cam) {
  // Depth of the plane z = 2 + 0.3 x in the camera frame, along each pixel's ray.
  cv::Mat depth(cam.height, cam.width, CV_32FC1);
  for (int v = 0; v < cam.height; ++v) {
    for (int u = 0; u < cam.width; ++u) {
      const Eigen::Vector3d r = cam.ray(u, v);
      depth.at<float>(v, u) = static_cast<float>(2.0 / (1.0 - 0.3 * r.x()));
    }
  }
  return depth;
}

class UnprojectRoundTrip : public ::testing::TestWithParam<std::pair<int, int>> {};

TEST_P(UnprojectRoundTrip, ProjectsBackToSamePixelAndDepth) {
  const auto [w, h] = GetParam();
  const PinholeCamera cam = testCamera(w, h);
  cv::Mat depth = slantedPlaneDepth(cam);
  depth.at<float>(h / 2, w / 3) = std::numeric_limits<float>::quiet_NaN();
  depth.at<float>(h / 3, w / 2) = 0.0f;
  Eigen::Isometry3d T_W_C = Eigen::Isometry3d::Identity();
  T_W_C.linear() = rotationFromAxisAngle(Eigen::Vector3d(0.2, -0.4, 0.1));
  T_W_C.translation() = Eigen::Vector3d(0.5, -1.0, 3.0);
  const cv::Mat points = unprojectDepth(depth, cam, T_W_C);
  ASSERT_EQ(points.type(), CV_32FC3);
  EXPECT_TRUE(std::isnan(points.at<cv::Vec3f>(h / 2, w / 3)[0]));
  EXPECT_TRUE(std::isnan(points.at<cv::Vec3f>(h / 3, w / 2)[0]));
  for (int v = 0; v < h; v += 7) {
    for (int u = 0; u < w; u += 5) {
      const cv::Vec3f& q = points.at<cv::Vec3f>(v, u);
      if (std::isnan(q[0])) continue;
      const Eigen::Vector3d p_C = T_W_C.inverse() * Eigen::Vector3d(q[0], q[1], q[2]);
      const auto px = projectPoint(cam, p_C);
      ASSERT_TRUE(px);
      EXPECT_NEAR((*px)[0], u, 2e-4 * w);
      EXPECT_NEAR((*px)[1], v, 2e-4 * w);
      EXPECT_NEAR(p_C.z(), depth.at<float>(v, u), 1e-5);
    }
  }
  const cv::Mat rendered = renderDepth(points, cam, T_W_C);
  int compared = 0;
  for (int v = 0; v < h; ++v) {
    for (int u = 0; u < w; ++u) {
      const float a = depth.at<float>(v, u);
      if (!validDepth(a)) continue;
      ASSERT_TRUE(validDepth(rendered.at<float>(v, u))) << u << "," << v;
      EXPECT_NEAR(rendered.at<float>(v, u), a, 1e-4);
      ++compared;
    }
  }
  EXPECT_EQ(compared, w * h - 2);
}

INSTANTIATE_TEST_SUITE_P(Sizes, UnprojectRoundTrip,
                         ::testing::Values(std::make_pair(32, 24), std::make_pair(518, 392),
                                           std::make_pair(64, 128)));

TEST(Unprojection, RejectsWrongSizeOrType) {
  const PinholeCamera cam = testCamera(20, 10);
  EXPECT_THROW(unprojectDepth(cv::Mat(10, 21, CV_32FC1, cv::Scalar(1)), cam), Error);
  EXPECT_THROW(unprojectDepth(cv::Mat(10, 20, CV_64FC1, cv::Scalar(1)), cam), Error);
}

TEST(DepthConsistency, FlagsPixelsWherePointHeadDisagrees) {
  const PinholeCamera cam = testCamera(40, 30);
  const cv::Mat depth = slantedPlaneDepth(cam);
  Eigen::Isometry3d T_W_C = Eigen::Isometry3d::Identity();
  T_W_C.translation() = Eigen::Vector3d(1, 0, 0);
  cv::Mat points = unprojectDepth(depth, cam, T_W_C);
  points.at<cv::Vec3f>(5, 5)[2] += 0.5f;   // 25% off: inconsistent
  points.at<cv::Vec3f>(6, 6)[2] += 0.02f;  // 1% off: consistent at 5%
  points.at<cv::Vec3f>(7, 7)[0] = std::numeric_limits<float>::quiet_NaN();
  const cv::Mat mask = depthPointConsistency(depth, cam, T_W_C, points, DepthConsistencyConfig{});
  EXPECT_EQ(mask.at<std::uint8_t>(5, 5), 0);
  EXPECT_EQ(mask.at<std::uint8_t>(6, 6), 255);
  EXPECT_EQ(mask.at<std::uint8_t>(7, 7), 0);
  EXPECT_EQ(cv::countNonZero(mask), 40 * 30 - 2);
}

}  // namespace
}  // namespace carve::geometry
