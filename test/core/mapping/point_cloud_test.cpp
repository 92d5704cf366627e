#include "carve_ros/core/mapping/point_cloud.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <limits>
#include <vector>

#include "carve_ros/core/common/error.h"

namespace carve::mapping {
namespace {

// depthToPointCloud written the plain way (per pixel at<>, the pinhole maths inline): the
// reference it must equal bit for bit.
PointCloud referenceCloud(const cv::Mat& depth, const geometry::PinholeCamera& camera,
                          const cv::Mat& rgb, int stride) {
  PointCloud cloud;
  for (int v = 0; v < depth.rows; v += stride) {
    for (int u = 0; u < depth.cols; u += stride) {
      float z = 0.0f;
      if (depth.type() == CV_16UC1) {
        const std::uint16_t raw = depth.at<std::uint16_t>(v, u);
        if (raw == 0 || raw == 65535) continue;
        z = 0.001f * raw;
      } else {
        z = depth.at<float>(v, u);
        if (!std::isfinite(z) || z <= 0.0f) continue;
      }
      cloud.points.emplace_back(static_cast<float>((u - camera.cx) / camera.fx) * z,
                                static_cast<float>((v - camera.cy) / camera.fy) * z, z);
      if (!rgb.empty()) {
        const cv::Vec3b& c = rgb.at<cv::Vec3b>(v, u);
        cloud.colors.push_back({c[0], c[1], c[2]});
      }
    }
  }
  return cloud;
}

TEST(DepthToPointCloud, EqualsAReferenceUnprojectionForMetresAndMillimetres) {
  const int w = 131;
  const int h = 97;
  const geometry::PinholeCamera camera{110.0, 112.0, 65.2, 48.7, w, h};
  cv::Mat metres(h, w, CV_32FC1);
  cv::randu(metres, cv::Scalar(-0.5), cv::Scalar(6.0));  // about 8% invalid (<= 0)
  metres.at<float>(3, 5) = std::numeric_limits<float>::quiet_NaN();
  metres.at<float>(7, 2) = std::numeric_limits<float>::infinity();
  cv::Mat millimetres(h, w, CV_16UC1);
  cv::randu(millimetres, cv::Scalar(0), cv::Scalar(65536));
  millimetres.at<std::uint16_t>(0, 0) = 1234;
  millimetres.at<std::uint16_t>(0, 1) = 0;
  millimetres.at<std::uint16_t>(1, 1) = 65535;
  cv::Mat rgb(h, w, CV_8UC3);
  cv::randu(rgb, cv::Scalar::all(0), cv::Scalar::all(256));
  for (const cv::Mat& depth : {metres, millimetres}) {
    for (int stride : {1, 2, 3, 200}) {
      SCOPED_TRACE("type " + std::to_string(depth.type()) + " stride " + std::to_string(stride));
      for (const cv::Mat& colours : {cv::Mat(), rgb}) {
        const PointCloud cloud = depthToPointCloud(depth, camera, colours, stride);
        const PointCloud expected = referenceCloud(depth, camera, colours, stride);
        ASSERT_GT(expected.size(), 0u);
        EXPECT_EQ(cloud.points, expected.points);
        EXPECT_EQ(cloud.colors, expected.colors);
        EXPECT_FALSE(cloud.hasConfidence());
        EXPECT_EQ(cloud.validate(), "");
      }
    }
  }
  // A view with row padding.
  const cv::Rect roi(4, 3, 50, 40);
  const geometry::PinholeCamera small{40.0, 41.0, 25.0, 20.0, 50, 40};
  EXPECT_EQ(depthToPointCloud(metres(roi), small, rgb(roi), 1).points,
            referenceCloud(metres(roi).clone(), small, cv::Mat(), 1).points);
}

TEST(DepthToPointCloud, RejectsBadInput) {
  const geometry::PinholeCamera camera{10.0, 10.0, 2.0, 2.0, 4, 4};
  const cv::Mat depth(4, 4, CV_32FC1, cv::Scalar(1.0f));
  EXPECT_THROW(depthToPointCloud(cv::Mat(), camera), Error);
  EXPECT_THROW(depthToPointCloud(cv::Mat(4, 4, CV_64FC1), camera), Error);
  EXPECT_THROW(depthToPointCloud(depth, geometry::PinholeCamera{}), Error);
  EXPECT_THROW(depthToPointCloud(depth, camera, cv::Mat(3, 4, CV_8UC3)), Error);
  EXPECT_THROW(depthToPointCloud(depth, camera, cv::Mat(), 0), Error);
  EXPECT_EQ(depthToPointCloud(depth, camera, cv::Mat(), std::numeric_limits<int>::max()).size(),
            1u);
}

}  // namespace
}  // namespace carve::mapping
