#include "carve_ros/core/geometry/sim3.h"

#include <random>

#include <gtest/gtest.h>

#include "carve_ros/core/common/error.h"
#include "test_helpers.h"

namespace carve::geometry {
namespace {

TEST(Sim3, ComposeInverseAndMatrixAgree) {
  std::mt19937 rng(1);
  for (int trial = 0; trial < 20; ++trial) {
    const Sim3 a = testing::randomSim3(rng);
    const Sim3 b = testing::randomSim3(rng);
    const Eigen::Vector3d p(0.3, -1.2, 2.5);
    EXPECT_LT((a.compose(b).apply(p) - a.apply(b.apply(p))).norm(), 1e-9);
    EXPECT_LT((a.inverse().apply(a.apply(p)) - p).norm(), 1e-9);
    const Eigen::Vector4d h = (a * b).toMatrix() * p.homogeneous();
    EXPECT_LT((h.head<3>() - a.apply(b.apply(p))).norm(), 1e-9);
    const Sim3 back = Sim3::fromMatrix(a.toMatrix());
    EXPECT_NEAR(back.scale, a.scale, 1e-12);
    EXPECT_LT((back.R - a.R).norm(), 1e-9);
    EXPECT_LT((back.t - a.t).norm(), 1e-9);
  }
}

TEST(Sim3, ApplyToPoseKeepsOrientationAndMapsCentre) {
  std::mt19937 rng(2);
  const Sim3 S = testing::randomSim3(rng);
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = rotationFromAxisAngle(Eigen::Vector3d(0.1, 0.2, -0.3));
  T.translation() = Eigen::Vector3d(1, 2, 3);
  const Eigen::Isometry3d out = S.applyToPose(T);
  EXPECT_LT((out.translation() - S.apply(T.translation())).norm(), 1e-12);
  EXPECT_LT((out.linear() - S.R * T.linear()).norm(), 1e-12);
  // A point at depth z in the camera lands where S maps the point at depth z/scale... so the
  // camera-frame point p maps as S(T * p) = out * (scale * p).
  const Eigen::Vector3d p(0.5, -0.1, 2.0);
  EXPECT_LT((S.apply(T * p) - out * (S.scale * p)).norm(), 1e-9);
}

TEST(Sim3, FromMatrixRejectsNonSimilarity) {
  Eigen::Matrix4d M = Eigen::Matrix4d::Identity();
  M(0, 1) = 0.5;
  EXPECT_THROW(Sim3::fromMatrix(M), Error);
  EXPECT_THROW(Sim3::fromMatrix(-Eigen::Matrix4d::Identity()), Error);
}

}  // namespace
}  // namespace carve::geometry
