#include "carve_ros/core/geometry/gravity.h"

#include <cmath>
#include <random>

#include <gtest/gtest.h>

#include "carve_ros/core/geometry/rotation.h"

namespace carve::geometry {
namespace {

double angleDeg(const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
  return std::acos(std::clamp(a.normalized().dot(b.normalized()), -1.0, 1.0)) * 180.0 / M_PI;
}

// An optical frame (x right, y down, z forward) in a z-up world: yaw about z, then pitch down
// (positive looks at the floor), then roll about the viewing axis.
Eigen::Isometry3d camera(double yaw_deg, double pitch_deg, double roll_deg,
                         const Eigen::Vector3d& position = Eigen::Vector3d::Zero()) {
  const double k = M_PI / 180.0;
  // Level camera looking along +x: optical z = world x, optical x = world -y, optical y = -z.
  Eigen::Matrix3d level;
  level.col(0) = -Eigen::Vector3d::UnitY();
  level.col(1) = -Eigen::Vector3d::UnitZ();
  level.col(2) = Eigen::Vector3d::UnitX();
  const Eigen::Matrix3d R = Eigen::AngleAxisd(yaw_deg * k, Eigen::Vector3d::UnitZ()).matrix() *
                            level * Eigen::AngleAxisd(-pitch_deg * k, Eigen::Vector3d::UnitX()) *
                            Eigen::AngleAxisd(roll_deg * k, Eigen::Vector3d::UnitZ());
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = R;
  T.translation() = position;
  return T;
}

TEST(Gravity, UpFromCamerasIgnoresAConstantDownwardLook) {
  // A camera panning over a table while looking 30 degrees down, no roll.
  std::vector<Eigen::Isometry3d> poses;
  for (int i = 0; i < 12; ++i) poses.push_back(camera(-40.0 + 8.0 * i, 30.0, 0.0));
  ASSERT_NEAR(angleDeg(-camera(0, 30, 0).rotation().col(1), Eigen::Vector3d::UnitZ()), 30.0, 1e-9);
  EXPECT_LT(angleDeg(estimateUpFromCameras(poses), Eigen::Vector3d::UnitZ()), 0.5);
}

TEST(Gravity, UpFromCamerasToleratesSmallRoll) {
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> roll(-3.0, 3.0), pitch(10.0, 40.0);
  std::vector<Eigen::Isometry3d> poses;
  for (int i = 0; i < 30; ++i) poses.push_back(camera(12.0 * i, pitch(rng), roll(rng)));
  EXPECT_LT(angleDeg(estimateUpFromCameras(poses), Eigen::Vector3d::UnitZ()), 3.0);
}

TEST(Gravity, UpFromCamerasThatNeverTurnIsTheirUpAxis) {
  // Moving straight ahead: the x axes span a single direction; the mean -y decides.
  std::vector<Eigen::Isometry3d> poses;
  for (int i = 0; i < 5; ++i) poses.push_back(camera(20.0, 0.0, 0.0, Eigen::Vector3d(i, 0, 0)));
  EXPECT_LT(angleDeg(estimateUpFromCameras(poses), Eigen::Vector3d::UnitZ()), 1e-6);
  EXPECT_LT(angleDeg(estimateUpFromCameras({}), Eigen::Vector3d::UnitZ()), 1e-9);
}

TEST(Gravity, NormalsOfHorizontalSurfacesSnapTheEstimate) {
  std::mt19937 rng(5);
  std::normal_distribution<double> noise(0.0, 0.02);
  std::vector<Eigen::Vector3d> normals;
  auto add = [&](const Eigen::Vector3d& n, int count) {
    for (int i = 0; i < count; ++i)
      normals.push_back((n + Eigen::Vector3d(noise(rng), noise(rng), noise(rng))).normalized());
  };
  add(Eigen::Vector3d::UnitZ(), 800);   // floor
  add(-Eigen::Vector3d::UnitZ(), 200);  // a table's underside: the sign does not matter
  add(Eigen::Vector3d::UnitX(), 1500);  // walls
  add(Eigen::Vector3d(0, 1, 0.05), 1500);
  const Eigen::Vector3d off = rotationFromAxisAngle(Eigen::Vector3d(0.2, 0, 0)) *
                              Eigen::Vector3d::UnitZ();  // 11.5 degrees off
  const UpRefinement refined = refineUpWithNormals(off, normals);
  EXPECT_LT(angleDeg(refined.up, Eigen::Vector3d::UnitZ()), 0.3);
  EXPECT_GE(refined.supporting_normals, 900);

  // Too few horizontal normals: the estimate stays as it was.
  std::vector<Eigen::Vector3d> walls(normals.begin() + 1000, normals.end());
  walls.insert(walls.end(), normals.begin(), normals.begin() + 50);
  const UpRefinement kept = refineUpWithNormals(off, walls);
  EXPECT_LT(angleDeg(kept.up, off), 1e-9);
  EXPECT_EQ(kept.supporting_normals, 0);
}

TEST(Gravity, AlignedFrameHasZUpAtTheCameraLookingAlongX) {
  const Eigen::Isometry3d T_W_C = camera(70.0, 25.0, 0.0, Eigen::Vector3d(1, 2, 3));
  const Eigen::Isometry3d T_M_W = gravityAlignedFrame(T_W_C, Eigen::Vector3d::UnitZ());
  const Eigen::Isometry3d T_M_C = T_M_W * T_W_C;
  EXPECT_LT(T_M_C.translation().norm(), 1e-12);  // origin at the camera centre
  // World up is map z; the camera's view is in the map's x-z plane, ahead and down.
  EXPECT_LT(angleDeg(T_M_W.linear() * Eigen::Vector3d::UnitZ(), Eigen::Vector3d::UnitZ()), 1e-9);
  const Eigen::Vector3d view_M = T_M_C.linear().col(2);
  EXPECT_NEAR(view_M.y(), 0.0, 1e-12);
  EXPECT_GT(view_M.x(), 0.0);
  EXPECT_NEAR(std::atan2(-view_M.z(), view_M.x()) * 180.0 / M_PI, 25.0, 1e-9);
  EXPECT_NEAR(T_M_W.linear().determinant(), 1.0, 1e-12);
  // Looking straight down still gives a proper frame.
  const Eigen::Isometry3d down = gravityAlignedFrame(camera(0, 90, 0), Eigen::Vector3d::UnitZ());
  EXPECT_NEAR(down.linear().determinant(), 1.0, 1e-9);
  EXPECT_LT(angleDeg(down.linear() * Eigen::Vector3d::UnitZ(), Eigen::Vector3d::UnitZ()), 1e-6);
}

}  // namespace
}  // namespace carve::geometry
