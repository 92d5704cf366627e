#include "carve_ros/core/geometry/unprojection.h"

#include <cmath>
#include <cstring>
#include <limits>
#include <random>
#include <tuple>
#include <vector>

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

TEST(PixelRays, EqualTheCameraRaysExactly) {
  const PinholeCamera cam = testCamera(37, 23);
  const PixelRays rays(cam);
  ASSERT_EQ(rays.width(), 37);
  ASSERT_EQ(rays.height(), 23);
  for (int v = 0; v < cam.height; ++v) {
    for (int u = 0; u < cam.width; ++u) {
      EXPECT_EQ(rays.ray(u, v), cam.ray(u, v)) << u << "," << v;
      EXPECT_EQ(rays.point(u, v, 1.7), unprojectPixel(cam, u, v, 1.7)) << u << "," << v;
    }
  }
  // Another image size with the same intrinsics (as toOrganisedCloud's depth may have).
  const PixelRays other(cam, 5, 40);
  EXPECT_EQ(other.width(), 5);
  EXPECT_EQ(other.height(), 40);
  EXPECT_EQ(other.ray(4, 39), cam.ray(4, 39));
  EXPECT_EQ(PixelRays(cam, -1, 0).width(), 0);
}

TEST(Unprojection, EqualsUnprojectPixelBitForBit) {
  const PinholeCamera cam = testCamera(29, 17);
  cv::Mat depth = slantedPlaneDepth(cam);
  depth.at<float>(3, 4) = -1.0f;
  depth.at<float>(5, 6) = std::numeric_limits<float>::infinity();
  Eigen::Isometry3d T_W_C = Eigen::Isometry3d::Identity();
  T_W_C.linear() = rotationFromAxisAngle(Eigen::Vector3d(-0.3, 0.2, 0.5));
  T_W_C.translation() = Eigen::Vector3d(1.5, 2.0, -0.5);
  const cv::Mat points = unprojectDepth(depth, cam, T_W_C);
  for (int v = 0; v < cam.height; ++v) {
    for (int u = 0; u < cam.width; ++u) {
      const cv::Vec3f& q = points.at<cv::Vec3f>(v, u);
      const float d = depth.at<float>(v, u);
      if (!validDepth(d)) {
        EXPECT_TRUE(std::isnan(q[0]) && std::isnan(q[1]) && std::isnan(q[2])) << u << "," << v;
        continue;
      }
      const Eigen::Vector3d p = T_W_C.linear() * unprojectPixel(cam, u, v, d) + T_W_C.translation();
      EXPECT_EQ(q, cv::Vec3f(static_cast<float>(p.x()), static_cast<float>(p.y()),
                             static_cast<float>(p.z())))
          << u << "," << v;
    }
  }
}

// The (u, v, z) forEachValidPixel visits, in order.
std::vector<std::tuple<int, int, float>> visited(const cv::Mat& depth, int stride) {
  std::vector<std::tuple<int, int, float>> out;
  forEachValidPixel(depth, stride, [&](int u, int v, float z) { out.emplace_back(u, v, z); });
  return out;
}

TEST(ForEachValidPixel, VisitsEveryStrideThValidMetricPixelInRowMajorOrder) {
  cv::Mat depth(5, 7, CV_32FC1);
  for (int v = 0; v < 5; ++v) {
    for (int u = 0; u < 7; ++u) depth.at<float>(v, u) = 1.0f + u + 10.0f * v;
  }
  depth.at<float>(0, 2) = std::numeric_limits<float>::quiet_NaN();
  depth.at<float>(2, 0) = 0.0f;
  depth.at<float>(2, 4) = -3.0f;
  depth.at<float>(4, 6) = std::numeric_limits<float>::infinity();
  const auto all = visited(depth, 1);
  EXPECT_EQ(all.size(), 35u - 4u);
  EXPECT_EQ(all.front(), std::make_tuple(0, 0, 1.0f));
  EXPECT_EQ(all[1], std::make_tuple(1, 0, 2.0f));
  EXPECT_EQ(all[2], std::make_tuple(3, 0, 4.0f));  // (2, 0) is NaN
  EXPECT_EQ(all.back(), std::make_tuple(5, 4, 46.0f));
  // Stride 2: rows 0, 2, 4 and columns 0, 2, 4, 6, less the four invalid pixels among them.
  const std::vector<std::tuple<int, int, float>> expected = {
      {0, 0, 1.0f},  {4, 0, 5.0f},  {6, 0, 7.0f},  {2, 2, 23.0f},
      {6, 2, 27.0f}, {0, 4, 41.0f}, {2, 4, 43.0f}, {4, 4, 45.0f}};
  EXPECT_EQ(visited(depth, 2), expected);
  // A stride past the image keeps only (0, 0); no overflow for the largest int.
  EXPECT_EQ(visited(depth, std::numeric_limits<int>::max()),
            (std::vector<std::tuple<int, int, float>>{{0, 0, 1.0f}}));
  EXPECT_TRUE(visited(depth, 0).empty());
  // A view (row padding) is read through its own row pointers.
  const cv::Mat view = depth(cv::Rect(1, 1, 3, 2));
  EXPECT_EQ(visited(view, 1).front(), std::make_tuple(0, 0, 12.0f));
  EXPECT_EQ(visited(view, 1).size(), 6u);
}

TEST(ForEachValidPixel, ReadsMillimetresAndSkipsZeroAndSaturated) {
  cv::Mat depth(2, 3, CV_16UC1);
  const std::uint16_t values[6] = {1000, 0, 65535, 2500, 1, 65534};
  std::memcpy(depth.data, values, sizeof(values));
  const std::vector<std::tuple<int, int, float>> expected = {
      {0, 0, 0.001f * 1000}, {0, 1, 0.001f * 2500}, {1, 1, 0.001f * 1}, {2, 1, 0.001f * 65534}};
  EXPECT_EQ(visited(depth, 1), expected);
  EXPECT_TRUE(visited(cv::Mat(2, 2, CV_64FC1, cv::Scalar(1.0)), 1).empty());  // other types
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
