#include "carve_ros/core/mapping/keyframe_pose_correction.h"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <string>

#include "carve_ros/core/common/error.h"

namespace carve::mapping {
namespace {

PoseFields fields(const Eigen::Vector3d& position, const Eigen::Quaterniond& q) {
  PoseFields f;
  f.position = position;
  f.orientation_xyzw = Eigen::Vector4d(q.x(), q.y(), q.z(), q.w());
  return f;
}

// The message of the error fromFields throws ("" when it does not throw).
std::string errorOf(const std::vector<std::int64_t>& stamps, const std::vector<PoseFields>& poses) {
  try {
    KeyframePoseCorrection::fromFields(stamps, poses);
  } catch (const Error& e) {
    return e.what();
  }
  return "";
}

TEST(KeyframePoseCorrection, BuildsPosesFromValidFields) {
  const Eigen::Quaterniond q(Eigen::AngleAxisd(0.7, Eigen::Vector3d(1, 2, 3).normalized()));
  const auto c = KeyframePoseCorrection::fromFields(
      {10, 20}, {fields({1, 2, 3}, q), fields({0, 0, 0}, Eigen::Quaterniond::Identity())});
  ASSERT_EQ(c.size(), 2u);
  EXPECT_EQ(c.stamps_ns[0], 10);
  EXPECT_EQ(c.stamps_ns[1], 20);
  EXPECT_TRUE(c.T_M_C[0].translation().isApprox(Eigen::Vector3d(1, 2, 3)));
  EXPECT_TRUE(c.T_M_C[0].linear().isApprox(q.toRotationMatrix(), 1e-12));
  EXPECT_TRUE(c.T_M_C[1].isApprox(Eigen::Isometry3d::Identity()));
  EXPECT_EQ(KeyframePoseCorrection::fromFields({}, {}).size(), 0u);
}

TEST(KeyframePoseCorrection, NormalisesANearlyUnitQuaternion) {
  PoseFields f;
  f.orientation_xyzw = Eigen::Vector4d(0.0, 0.0, 0.0, 1.004);  // |q|^2 = 1.008
  const auto c = KeyframePoseCorrection::fromFields({1}, {f});
  EXPECT_NEAR((c.T_M_C[0].linear() - Eigen::Matrix3d::Identity()).norm(), 0.0, 1e-12);
}

TEST(KeyframePoseCorrection, RejectsMalformedFieldsNamingThem) {
  const PoseFields good;
  std::string what = errorOf({1, 2, 3}, {good, good});
  EXPECT_NE(what.find("poses: 2 poses for 3 keyframe_stamps"), std::string::npos) << what;

  PoseFields nan_position;
  nan_position.position.y() = std::numeric_limits<double>::quiet_NaN();
  what = errorOf({1, 2}, {good, nan_position});
  EXPECT_NE(what.find("poses[1].position"), std::string::npos) << what;
  EXPECT_NE(what.find("finite"), std::string::npos) << what;

  PoseFields inf_orientation;
  inf_orientation.orientation_xyzw.x() = std::numeric_limits<double>::infinity();
  what = errorOf({1}, {inf_orientation});
  EXPECT_NE(what.find("poses[0].orientation"), std::string::npos) << what;

  PoseFields half;
  half.orientation_xyzw = Eigen::Vector4d(0.0, 0.0, 0.0, 0.5);
  what = errorOf({1, 2, 3}, {good, good, half});
  EXPECT_NE(what.find("poses[2].orientation"), std::string::npos) << what;
  EXPECT_NE(what.find("|q|^2 0.25"), std::string::npos) << what;

  PoseFields zero;
  zero.orientation_xyzw.setZero();
  what = errorOf({1}, {zero});
  EXPECT_NE(what.find("poses[0].orientation"), std::string::npos) << what;

  what = errorOf({5, 6, 5}, {good, good, good});
  EXPECT_NE(what.find("keyframe_stamps[2]"), std::string::npos) << what;
  EXPECT_NE(what.find("repeats keyframe_stamps[0]"), std::string::npos) << what;
}

TEST(KeyframePoseCorrection, TransformedComposesTheFrameChange) {
  const Eigen::Quaterniond q(Eigen::AngleAxisd(0.3, Eigen::Vector3d::UnitZ()));
  const auto c = KeyframePoseCorrection::fromFields({7}, {fields({1, 0, 0}, q)});
  const Eigen::Isometry3d T_W_M(Eigen::Translation3d(0, 2, 0) *
                                Eigen::AngleAxisd(M_PI / 2, Eigen::Vector3d::UnitZ()));
  const auto w = c.transformed(T_W_M);
  ASSERT_EQ(w.size(), 1u);
  EXPECT_EQ(w.stamps_ns[0], 7);
  EXPECT_TRUE(w.T_M_C[0].isApprox(T_W_M * c.T_M_C[0]));
  EXPECT_TRUE(w.T_M_C[0].translation().isApprox(Eigen::Vector3d(0, 3, 0), 1e-12));
}

}  // namespace
}  // namespace carve::mapping
