#include "carve_ros/core/sim/camera_path.h"

#include <cmath>

#include <gtest/gtest.h>

#include "carve_ros/core/common/error.h"
#include "carve_ros/core/sim/sim_scene.h"

namespace carve::sim {
namespace {

class CameraPathTest : public ::testing::TestWithParam<PathKind> {
 protected:
  CameraPath path() const {
    CameraPath::Config config;
    config.kind = GetParam();
    config.speed_mps = 0.5;
    return CameraPath(config);
  }
};

TEST_P(CameraPathTest, MovesAtTheConfiguredHorizontalSpeed) {
  const CameraPath p = path();
  const double dt = 0.01;
  for (double t = 0.0; t < 30.0; t += 0.37) {
    const Eigen::Vector3d a = p.T_W_C(t).translation(), b = p.T_W_C(t + dt).translation();
    EXPECT_NEAR((b - a).head<2>().norm() / dt, 0.5, 0.5 * 0.01) << "t=" << t;
  }
}

TEST_P(CameraPathTest, PosesAreRigidOpticalFramesLookingIntoTheRoom) {
  const CameraPath p = path();
  const SimScene scene;
  for (double t = 0.0; t < p.lapLength_m() / 0.5; t += 0.2) {
    const Eigen::Isometry3d T = p.T_W_C(t);
    const Eigen::Matrix3d R = T.linear();
    EXPECT_LT((R.transpose() * R - Eigen::Matrix3d::Identity()).norm(), 1e-12);
    EXPECT_NEAR(R.determinant(), 1.0, 1e-12);
    // REP 103 optical axes: y (down) points mostly down the world z, x stays near horizontal.
    EXPECT_LT(R.col(1).z(), -0.9);
    EXPECT_LT(std::abs(R.col(0).z()), 0.1);
    EXPECT_LT(R.col(2).z(), 0.0);  // looking slightly down
    // The camera keeps clear of every object and wall by 25 cm.
    const Eigen::Vector3d c = T.translation();
    EXPECT_NEAR(c.z(), 1.4, 0.05);
    for (const Eigen::Vector3d& offset :
         {Eigen::Vector3d(0.25, 0, 0), Eigen::Vector3d(-0.25, 0, 0), Eigen::Vector3d(0, 0.25, 0),
          Eigen::Vector3d(0, -0.25, 0), Eigen::Vector3d(0, 0, -0.25), Eigen::Vector3d(0, 0, 0)}) {
      EXPECT_TRUE(scene.isFree(c + offset)) << "t=" << t << " at " << c.transpose();
    }
    // Something to see at least a metre away straight ahead.
    const auto hit = scene.raycast(c, R.col(2));
    ASSERT_TRUE(hit);
    EXPECT_GT(hit->distance_m, 1.0);
  }
}

TEST_P(CameraPathTest, IsSmooth) {
  const CameraPath p = path();
  const double dt = 1.0 / 30.0;
  for (double t = 0.0; t < 20.0; t += dt) {
    const Eigen::Isometry3d a = p.T_W_C(t), b = p.T_W_C(t + dt);
    const double angle = Eigen::AngleAxisd(a.linear().transpose() * b.linear()).angle();
    EXPECT_LT(angle, 0.07) << "t=" << t;  // < 4 degrees per frame at 30 fps
    EXPECT_LT((b.translation() - a.translation()).norm(), 0.03);
  }
}

INSTANTIATE_TEST_SUITE_P(Paths, CameraPathTest,
                         ::testing::Values(PathKind::kOrbit, PathKind::kLemniscate),
                         [](const auto& info) { return std::string(pathKindName(info.param)); });

TEST(CameraPath, ZeroSpeedStaysPut) {
  CameraPath::Config config;
  config.speed_mps = 0.0;
  const CameraPath p(config);
  EXPECT_TRUE(p.T_W_C(0.0).translation().head<2>().isApprox(p.T_W_C(5.0).translation().head<2>()));
}

TEST(CameraPath, RejectsBadConfig) {
  CameraPath::Config config;
  config.speed_mps = -1.0;
  EXPECT_THROW(CameraPath{config}, Error);
  config = CameraPath::Config();
  config.radii_m.x() = 0.0;
  EXPECT_THROW(CameraPath{config}, Error);
}

}  // namespace
}  // namespace carve::sim

namespace carve::sim {
namespace {

TEST(CameraPath, LineCrossesTheRoomOnceAndStops) {
  CameraPath::Config config;
  config.kind = PathKind::kLine;
  config.speed_mps = 0.5;
  const CameraPath p(config);
  EXPECT_NEAR(p.lapLength_m(), 2.0 * config.radii_m.x(), 1e-6);
  const SimScene scene;
  const double end_s = p.lapLength_m() / config.speed_mps;
  for (double t = 0.0; t < end_s - 0.05; t += 0.1) {
    const Eigen::Vector3d a = p.T_W_C(t).translation(), b = p.T_W_C(t + 0.01).translation();
    EXPECT_NEAR((b - a).head<2>().norm() / 0.01, 0.5, 0.005) << "t=" << t;
    EXPECT_NEAR(a.y(), config.centre_m.y(), 1e-9);  // straight: it never comes back
    EXPECT_TRUE(scene.isFree(a)) << "t=" << t << " at " << a.transpose();
    const auto hit = scene.raycast(a, p.T_W_C(t).linear().col(2));
    ASSERT_TRUE(hit);
    EXPECT_GT(hit->distance_m, 0.5);
  }
  // Past the far end it stands still there.
  EXPECT_TRUE(p.T_W_C(end_s + 1.0)
                  .translation()
                  .head<2>()
                  .isApprox(p.T_W_C(end_s + 5.0).translation().head<2>(), 1e-9));
  EXPECT_EQ(parsePathKind("line"), PathKind::kLine);
  EXPECT_STREQ(pathKindName(PathKind::kLine), "line");
}

}  // namespace
}  // namespace carve::sim
