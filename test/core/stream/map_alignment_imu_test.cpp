// map_alignment: gravity with an accelerometer's up (MapAnchor::observe's up_in_first_camera).
#include <cmath>
#include <iostream>
#include <random>

#include <gtest/gtest.h>

#include "carve_ros/core/common/error.h"
#include "carve_ros/core/geometry/accelerometer_gravity.h"
#include "carve_ros/core/stream/map_alignment.h"

namespace carve::stream {
namespace {

constexpr double kG = 9.81;

double angleDeg(const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
  return std::acos(std::clamp(a.normalized().dot(b.normalized()), -1.0, 1.0)) * 180.0 / M_PI;
}

// A camera held with 15 degrees of roll, looking 20 degrees down, carried straight ahead along
// world x (z up) for 1 s: the images alone cannot see the roll (the camera's x axis never turns,
// and there is no depth for horizontal surfaces), an accelerometer does.
struct TiltedWalk {
  std::vector<Eigen::Isometry3d> T_W_C;
  std::vector<std::int64_t> stamps_ns;
  WindowResult window;  // poses in the chain frame = the first camera's optical frame
};

TiltedWalk tiltedWalk() {
  TiltedWalk walk;
  Eigen::Matrix3d R_W_level;  // optical axes of a level camera looking along world x
  R_W_level.col(0) = -Eigen::Vector3d::UnitY();
  R_W_level.col(1) = -Eigen::Vector3d::UnitZ();
  R_W_level.col(2) = Eigen::Vector3d::UnitX();
  const Eigen::Matrix3d R_W_C =
      R_W_level * Eigen::AngleAxisd(-20.0 * M_PI / 180.0, Eigen::Vector3d::UnitX()).matrix() *
      Eigen::AngleAxisd(15.0 * M_PI / 180.0, Eigen::Vector3d::UnitZ()).matrix();
  walk.window.first_in_chain = true;
  for (int i = 0; i < 6; ++i) {
    Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
    T.linear() = R_W_C;
    T.translation() = Eigen::Vector3d(0.2 * i, 0.0, 1.4);
    walk.T_W_C.push_back(T);
    walk.stamps_ns.push_back(200000000LL * i);
  }
  for (std::size_t i = 0; i < walk.T_W_C.size(); ++i) {
    FrameOutput out;
    out.stamp_ns = walk.stamps_ns[i];
    out.T_W_C = walk.T_W_C.front().inverse() * walk.T_W_C[i];
    out.camera = geometry::PinholeCamera{100.0, 100.0, 80.0, 60.0, 160, 120};
    walk.window.frames.push_back(out);
  }
  return walk;
}

TEST(MapAlignmentImu, TiltedCameraWithNoisyAccelerometerGivesUpWithinOneDegree) {
  const TiltedWalk walk = tiltedWalk();
  const Eigen::Matrix3d R_C_W = walk.T_W_C.front().linear().transpose();
  const Eigen::Vector3d true_up_chain = R_C_W * Eigen::Vector3d::UnitZ();

  // 200 Hz, 0.3 m/s^2 white noise per axis, a 0.05 m/s^2 bias, and the walk's bob: 0.8 m/s^2 at
  // 2 Hz vertically and 0.5 m/s^2 at 1 Hz sideways (zero mean over whole periods).
  geometry::AccelerometerGravity imu;
  std::mt19937 rng(11);
  std::normal_distribution<double> noise(0.0, 0.3);
  for (int i = 0; i <= 200; ++i) {
    const double t = i * 0.005;
    const Eigen::Vector3d a_W(0.0, 0.5 * std::sin(2 * M_PI * t), 0.8 * std::sin(4 * M_PI * t));
    const Eigen::Vector3d f_C = R_C_W * (a_W + kG * Eigen::Vector3d::UnitZ()) +
                                Eigen::Vector3d(noise(rng), noise(rng), noise(rng)) +
                                Eigen::Vector3d(0.05, -0.05, 0.05);
    imu.addSample(static_cast<std::int64_t>(std::llround(t * 1e9)), f_C);
  }
  const auto up_C0 = imu.upInCamera(walk.stamps_ns.front(), walk.stamps_ns.back());
  ASSERT_TRUE(up_C0.has_value())
      << imu.estimate(walk.stamps_ns.front(), walk.stamps_ns.back()).problem;

  MapAnchor with_imu(MapAlignment::kGravity);
  EXPECT_TRUE(with_imu.observe(walk.window, std::nullopt, up_C0));
  EXPECT_EQ(with_imu.upSource(), "imu");
  const Eigen::Isometry3d fixed = with_imu.T_map_chain();
  const Eigen::Matrix3d R_map_chain = fixed.linear();
  const Eigen::Vector3d map_z_chain = R_map_chain.transpose().col(2);
  const double imu_error = angleDeg(map_z_chain, true_up_chain);

  MapAnchor images(MapAlignment::kGravity);
  images.observe(walk.window);
  EXPECT_EQ(images.upSource(), "images");
  const double images_error =
      angleDeg(images.T_map_chain().linear().transpose().col(2), true_up_chain);
  std::cout << "[          ] map z vs true up: imu " << imu_error << " deg, images only "
            << images_error << " deg\n";
  EXPECT_LT(imu_error, 1.0);
  EXPECT_GT(images_error, 10.0);  // the roll the images could not see

  // x is still the first camera's viewing direction made horizontal; the origin is the camera.
  const Eigen::Isometry3d T_map_C0 = with_imu.T_map_chain() * walk.window.frames.front().T_W_C;
  const Eigen::Vector3d view_map = T_map_C0.linear().col(2);
  EXPECT_NEAR(view_map.y(), 0.0, 1e-9);
  EXPECT_GT(view_map.x(), 0.9);
  EXPECT_LT(T_map_C0.translation().norm(), 1e-9);
  // The map frame does not move with later windows of the chain.
  WindowResult later = walk.window;
  later.first_in_chain = false;
  with_imu.observe(later, std::nullopt, Eigen::Vector3d(1.0, 0.0, 0.0));
  EXPECT_TRUE(with_imu.T_map_chain().isApprox(fixed));
  with_imu.reset();
  EXPECT_EQ(with_imu.upSource(), "none");
}

TEST(MapAlignmentImu, OdomFallbackUsesTheImuAndBadUpVectorsAreRefused) {
  const TiltedWalk walk = tiltedWalk();
  const Eigen::Vector3d true_up_chain =
      walk.T_W_C.front().linear().transpose() * Eigen::Vector3d::UnitZ();
  MapAnchor odom(MapAlignment::kOdom);
  EXPECT_FALSE(odom.observe(walk.window, std::nullopt, 2.0 * true_up_chain));  // any length
  EXPECT_EQ(odom.upSource(), "imu");
  EXPECT_LT(angleDeg(odom.T_map_chain().linear().transpose().col(2), true_up_chain), 1e-6);
  EXPECT_TRUE(odom.observe(walk.window, Eigen::Isometry3d::Identity(), true_up_chain));
  EXPECT_EQ(odom.upSource(), "none");

  MapAnchor camera(MapAlignment::kCamera);
  camera.observe(walk.window, std::nullopt, true_up_chain);
  EXPECT_EQ(camera.upSource(), "none");

  MapAnchor gravity(MapAlignment::kGravity);
  EXPECT_THROW(gravity.observe(walk.window, std::nullopt, Eigen::Vector3d::Zero()), Error);
  EXPECT_THROW(gravity.observe(walk.window, std::nullopt, Eigen::Vector3d(NAN, 1, 0)), Error);
  EXPECT_FALSE(gravity.anchored());
}

}  // namespace
}  // namespace carve::stream
