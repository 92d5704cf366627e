#include "carve_ros/core/sim/imu_synthesiser.h"

#include <cmath>
#include <iostream>
#include <vector>

#include <gtest/gtest.h>

#include "carve_ros/core/common/error.h"
#include "carve_ros/core/sim/camera_path.h"

namespace carve::sim {
namespace {

constexpr double kDeg = M_PI / 180.0;

std::vector<StampedPose> framePoses(const CameraPath& path, double fps, int frames) {
  std::vector<StampedPose> poses;
  for (int i = 0; i < frames; ++i) {
    poses.push_back({1000000000 + std::llround(i / fps * 1e9), path.T_W_C(i / fps)});
  }
  return poses;
}

// The exact reading of an IMU mounted at T_C_I on the path, at time_s (fine central differences
// of the path, over +-20 ms).
ImuSample exactReading(const CameraPath& path, const Eigen::Isometry3d& T_C_I, double time_s) {
  const double h = 0.02;  // the path is arc-length tabulated every ~5 ms: average over kinks
  auto T_W_I = [&](double t) { return path.T_W_C(t) * T_C_I; };
  const Eigen::Vector3d a_W = (T_W_I(time_s + h).translation() - 2.0 * T_W_I(time_s).translation() +
                               T_W_I(time_s - h).translation()) /
                              (h * h);
  const Eigen::Matrix3d R = T_W_I(time_s).linear();
  const Eigen::AngleAxisd delta(
      Eigen::Matrix3d(T_W_I(time_s - h).linear().transpose() * T_W_I(time_s + h).linear()));
  ImuSample sample;
  sample.linear_acceleration_I = R.transpose() * (a_W + Eigen::Vector3d(0, 0, 9.81));
  sample.angular_velocity_I = delta.axis() * delta.angle() / (2.0 * h);
  return sample;
}

TEST(ImuSynthesiser, MatchesTheExactSpecificForceOfATiltedCameraPath) {
  CameraPath::Config path_config;
  path_config.tilt_rad = 15.0 * kDeg;
  const CameraPath path(path_config);
  ImuSynthesiser::Config config;
  config.accel_noise_mps2 = 0.0;
  const ImuSynthesiser imu(config);
  const auto samples = imu.synthesise(framePoses(path, 30.0, 91));  // 3 s
  ASSERT_EQ(samples.size(), 601u);
  EXPECT_EQ(samples.front().stamp_ns, 1000000000);
  EXPECT_EQ(samples.back().stamp_ns, 4000000000);

  double worst_accel = 0.0, worst_gyro = 0.0, worst_angle_deg = 0.0, largest_motion = 0.0;
  for (const auto& sample : samples) {
    const double time_s = 1e-9 * (sample.stamp_ns - 1000000000);
    if (time_s < 0.05 || time_s > 2.95) continue;  // the end intervals copy their neighbour
    const ImuSample exact = exactReading(path, config.T_C_I, time_s);
    worst_accel =
        std::max(worst_accel, (sample.linear_acceleration_I - exact.linear_acceleration_I).norm());
    worst_gyro =
        std::max(worst_gyro, (sample.angular_velocity_I - exact.angular_velocity_I).norm());
    const double cos_angle =
        sample.linear_acceleration_I.normalized().dot(exact.linear_acceleration_I.normalized());
    worst_angle_deg = std::max(worst_angle_deg, std::acos(std::min(1.0, cos_angle)) / kDeg);
    largest_motion = std::max(largest_motion, std::abs(exact.linear_acceleration_I.norm() - 9.81));
  }
  std::cout << "synthetic vs exact IMU on the built-in path (30 fps poses): accel " << worst_accel
            << " m/s^2 (" << worst_angle_deg << " deg), gyro " << worst_gyro
            << " rad/s; path acceleration changes |f| by up to " << largest_motion << "\n";
  EXPECT_LT(worst_accel, 0.005);
  EXPECT_LT(worst_angle_deg, 0.05);
  EXPECT_LT(worst_gyro, 0.02);
  EXPECT_GT(largest_motion, 0.05);  // the path's own acceleration is in the reading
}

TEST(ImuSynthesiser, AtRestReadsGravityReactionInTheImuFrame) {
  Eigen::Isometry3d T_W_C = Eigen::Isometry3d::Identity();
  T_W_C.linear() = (Eigen::AngleAxisd(0.4, Eigen::Vector3d::UnitZ()) *
                    Eigen::AngleAxisd(-1.2, Eigen::Vector3d::UnitX()))
                       .toRotationMatrix();
  T_W_C.translation() = Eigen::Vector3d(1, 2, 1.5);
  std::vector<StampedPose> poses;
  for (int i = 0; i < 5; ++i) poses.push_back({i * 100000000LL, T_W_C});
  ImuSynthesiser::Config config;
  config.accel_noise_mps2 = 0.0;
  const auto samples = ImuSynthesiser(config).synthesise(poses);
  ASSERT_EQ(samples.size(), 81u);  // 0.4 s at 200 Hz
  const Eigen::Matrix3d R_W_I = T_W_C.linear() * config.T_C_I.linear();
  for (const auto& sample : samples) {
    EXPECT_LT(
        (sample.linear_acceleration_I - R_W_I.transpose() * Eigen::Vector3d(0, 0, 9.81)).norm(),
        1e-9);
    EXPECT_LT(sample.angular_velocity_I.norm(), 1e-9);
  }
  // The default mount: IMU z (up) is optical -y, so a level camera's IMU reads +9.81 on z.
  Eigen::Isometry3d level = Eigen::Isometry3d::Identity();
  level.linear() << 0, 0, 1, -1, 0, 0, 0, -1, 0;  // optical axis along world x
  for (auto& pose : poses) pose.T_W_C = level;
  const auto level_samples = ImuSynthesiser(config).synthesise(poses);
  EXPECT_LT((level_samples[3].linear_acceleration_I - Eigen::Vector3d(0, 0, 9.81)).norm(), 1e-9);
}

TEST(ImuSynthesiser, GravityOnlyLeavesThePathsAccelerationOut) {
  CameraPath::Config path_config;
  path_config.tilt_rad = 15.0 * kDeg;
  const CameraPath path(path_config);
  const auto poses = framePoses(path, 30.0, 31);
  ImuSynthesiser::Config config;
  config.accel_noise_mps2 = 0.0;
  config.include_motion = false;
  const auto samples = ImuSynthesiser(config).synthesise(poses);
  for (std::size_t i = 0; i < samples.size(); i += 20) {  // every 0.1 s: a pose's stamp
    const Eigen::Matrix3d R_W_I = poses[i * 3 / 20].T_W_C.linear() * config.T_C_I.linear();
    EXPECT_LT(
        (samples[i].linear_acceleration_I - R_W_I.transpose() * Eigen::Vector3d(0, 0, 9.81)).norm(),
        1e-9);
  }
}

TEST(ImuSynthesiser, NoiseHasTheConfiguredSpreadAndIsSeeded) {
  const CameraPath path{CameraPath::Config{}};
  const auto poses = framePoses(path, 30.0, 61);
  ImuSynthesiser::Config config;
  config.accel_noise_mps2 = 0.0;
  const auto clean = ImuSynthesiser(config).synthesise(poses);
  config.accel_noise_mps2 = 0.02;
  config.seed = 7;
  const auto noisy = ImuSynthesiser(config).synthesise(poses);
  const auto again = ImuSynthesiser(config).synthesise(poses);
  config.seed = 8;
  const auto other = ImuSynthesiser(config).synthesise(poses);
  ASSERT_EQ(noisy.size(), clean.size());
  double sum2 = 0.0;
  for (std::size_t i = 0; i < noisy.size(); ++i) {
    sum2 += (noisy[i].linear_acceleration_I - clean[i].linear_acceleration_I).squaredNorm();
    EXPECT_EQ(noisy[i].linear_acceleration_I, again[i].linear_acceleration_I);
  }
  const double sigma = std::sqrt(sum2 / (3.0 * noisy.size()));
  EXPECT_NEAR(sigma, 0.02, 0.002);
  EXPECT_NE(noisy[5].linear_acceleration_I, other[5].linear_acceleration_I);
}

TEST(ImuSynthesiser, Errors) {
  ImuSynthesiser::Config config;
  config.rate_hz = 0.0;
  EXPECT_NE(config.validate().find("rate_hz"), std::string::npos);
  EXPECT_THROW(ImuSynthesiser{config}, Error);
  const ImuSynthesiser imu{ImuSynthesiser::Config{}};
  EXPECT_THROW(imu.synthesise({{0, {}}, {1, {}}}), Error);
  try {
    imu.synthesise({{0, {}}, {10, {}}, {10, {}}});
    FAIL() << "expected carve::Error";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("pose 2"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace carve::sim
