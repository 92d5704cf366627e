#include "carve_ros/core/geometry/rotation.h"

#include <cmath>
#include <random>
#include <vector>

#include <gtest/gtest.h>

#include "carve_ros/core/geometry/weighted_median.h"

namespace carve::geometry {
namespace {

TEST(Rotation, QuaternionXYZWRoundTrip) {
  const Eigen::Vector4d xyzw(0.1, -0.2, 0.3, 0.9);
  const Eigen::Quaterniond q = quaternionFromXYZW(xyzw);
  EXPECT_NEAR(q.norm(), 1.0, 1e-12);
  EXPECT_NEAR(q.w(), 0.9 / xyzw.norm(), 1e-12);
  EXPECT_LT((quaternionToXYZW(q) - xyzw.normalized()).norm(), 1e-12);
  // Sign convention: w >= 0.
  EXPECT_LT((quaternionToXYZW(Eigen::Quaterniond(-q.coeffs())) - xyzw.normalized()).norm(), 1e-12);
}

TEST(Rotation, AxisAngleAndDistance) {
  const Eigen::Vector3d aa(0.3, -0.2, 0.5);
  const Eigen::Matrix3d R = rotationFromAxisAngle(aa);
  EXPECT_LT((axisAngleFromRotation(R) - aa).norm(), 1e-12);
  EXPECT_NEAR(rotationAngle(R), aa.norm(), 1e-12);
  EXPECT_NEAR(rotationDistance(R, R), 0.0, 1e-12);
  EXPECT_NEAR(rotationAngle(rotationFromAxisAngle(Eigen::Vector3d(0, 0, M_PI - 1e-9))), M_PI - 1e-9,
              1e-8);
}

TEST(Rotation, AverageOfSymmetricPerturbationsIsCentre) {
  const Eigen::Matrix3d C = rotationFromAxisAngle(Eigen::Vector3d(0.5, 0.1, -0.2));
  std::vector<Eigen::Matrix3d> rs;
  for (const double s : {-1.0, 1.0}) {
    for (int k = 0; k < 3; ++k) {
      rs.push_back(C * rotationFromAxisAngle(0.05 * s * Eigen::Vector3d::Unit(k)));
    }
  }
  EXPECT_LT(rotationDistance(averageRotations(rs, std::vector<double>(rs.size(), 1.0)), C), 1e-9);
}

TEST(Rotation, PoseFromCameraFromWorldInverts) {
  Eigen::Isometry3d T_W_C = Eigen::Isometry3d::Identity();
  T_W_C.linear() = rotationFromAxisAngle(Eigen::Vector3d(0.1, 0.7, -0.3));
  T_W_C.translation() = Eigen::Vector3d(1, -2, 0.5);
  const Eigen::Isometry3d back = poseFromCameraFromWorld(cameraFromWorldFromPose(T_W_C));
  EXPECT_LT((back.matrix() - T_W_C.matrix()).norm(), 1e-12);
}

TEST(WeightedMedian, HandComputedCases) {
  EXPECT_DOUBLE_EQ(median({3, 1, 2}), 2.0);
  EXPECT_DOUBLE_EQ(median({4, 1, 2, 3}), 2.5);
  EXPECT_TRUE(std::isnan(median({})));
  std::vector<double> buffer = {4, 1, 2, 3};
  EXPECT_DOUBLE_EQ(medianInPlace(buffer), 2.5);  // median's value on a buffer it reorders
  EXPECT_EQ(buffer.size(), 4u);
  EXPECT_DOUBLE_EQ(weightedMedian({1, 2, 3}, {1, 1, 1}), 2.0);
  EXPECT_DOUBLE_EQ(weightedMedian({1, 2, 3}, {1, 1, 5}), 3.0);
  EXPECT_DOUBLE_EQ(weightedMedian({1, 2, 3, 4}, {1, 1, 1, 1}), 2.5);
  EXPECT_DOUBLE_EQ(weightedMedian({1, 100}, {3, 0}), 1.0);
  EXPECT_DOUBLE_EQ(percentile({0, 10, 20, 30, 40}, 25), 10.0);
  EXPECT_DOUBLE_EQ(percentile({0, 10}, 50), 5.0);
  EXPECT_DOUBLE_EQ(medianAbsoluteDeviation({1, 2, 3, 4, 100}), 1.0);
}

}  // namespace
}  // namespace carve::geometry
