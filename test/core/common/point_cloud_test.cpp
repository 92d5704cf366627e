#include "carve_ros/core/common/point_cloud.h"

#include <cmath>

#include <gtest/gtest.h>

namespace carve {
namespace {

PointCloud twoPoints() {
  PointCloud cloud;
  cloud.points = {{1.0f, 0.0f, 0.0f}, {0.0f, 2.0f, -1.0f}};
  return cloud;
}

TEST(PointCloud, ValidateNamesTheInconsistentField) {
  PointCloud cloud = twoPoints();
  EXPECT_EQ(cloud.validate(), "");
  EXPECT_FALSE(cloud.hasColors());
  EXPECT_FALSE(cloud.hasConfidence());
  cloud.colors = {Rgb{1, 2, 3}};
  EXPECT_EQ(cloud.validate(), "colors has 1 entries, expected 2 (one per point) or none");
  cloud.colors.push_back(Rgb{4, 5, 6});
  cloud.confidence = {0.5f, 0.25f, 1.0f};
  EXPECT_EQ(cloud.validate(), "confidence has 3 entries, expected 2 (one per point) or none");
  cloud.confidence.pop_back();
  EXPECT_EQ(cloud.validate(), "");
  EXPECT_TRUE(cloud.hasColors());
  EXPECT_TRUE(cloud.hasConfidence());
}

TEST(PointCloud, TransformedMovesPointsAndKeepsAttributes) {
  PointCloud cloud_A = twoPoints();
  cloud_A.colors = {Rgb{1, 2, 3}, Rgb{4, 5, 6}};
  cloud_A.confidence = {0.5f, 0.25f};
  Eigen::Isometry3d T_B_A = Eigen::Isometry3d::Identity();
  T_B_A.linear() = Eigen::AngleAxisd(M_PI / 2, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  T_B_A.translation() = Eigen::Vector3d(0.5, 0.0, 1.0);
  const PointCloud cloud_B = cloud_A.transformed(T_B_A);
  ASSERT_EQ(cloud_B.size(), 2u);
  // z-rotation by 90 degrees: (x, y) -> (-y, x), then the translation.
  EXPECT_TRUE(cloud_B.points[0].isApprox(Eigen::Vector3f(0.5f, 1.0f, 1.0f), 1e-6f));
  EXPECT_TRUE(cloud_B.points[1].isApprox(Eigen::Vector3f(-1.5f, 0.0f, 0.0f), 1e-6f));
  EXPECT_EQ(cloud_B.colors, cloud_A.colors);
  EXPECT_EQ(cloud_B.confidence, cloud_A.confidence);
  EXPECT_EQ(cloud_A.points[0], Eigen::Vector3f(1.0f, 0.0f, 0.0f));  // the source is unchanged
}

TEST(PointCloud, ReserveAndClearCoverEveryField) {
  PointCloud cloud;
  cloud.reserve(16);
  EXPECT_GE(cloud.points.capacity(), 16u);
  EXPECT_GE(cloud.colors.capacity(), 16u);
  EXPECT_GE(cloud.confidence.capacity(), 16u);
  cloud = twoPoints();
  cloud.colors = {Rgb{1, 2, 3}, Rgb{4, 5, 6}};
  cloud.confidence = {0.5f, 0.25f};
  EXPECT_FALSE(cloud.empty());
  cloud.clear();
  EXPECT_TRUE(cloud.empty());
  EXPECT_FALSE(cloud.hasColors());
  EXPECT_FALSE(cloud.hasConfidence());
}

}  // namespace
}  // namespace carve
