#include "carve_ros/core/geometry/accelerometer_gravity.h"

#include <cmath>
#include <random>

#include <gtest/gtest.h>

#include "carve_ros/core/common/error.h"

namespace carve::geometry {
namespace {

constexpr double kG = 9.81;
constexpr std::int64_t kMs = 1000000;

double angleDeg(const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
  return std::acos(std::clamp(a.normalized().dot(b.normalized()), -1.0, 1.0)) * 180.0 / M_PI;
}

TEST(AccelerometerGravity, AtRestUpIsTheMeanSpecificForceNotItsNegation) {
  // A camera looking level: optical y is down, so up is -y in the camera frame, and an
  // accelerometer at rest reads +9.81 along up (the ground's reaction).
  AccelerometerGravity gravity;
  std::mt19937 rng(3);
  std::normal_distribution<double> noise(0.0, 0.05);
  for (int i = 0; i < 100; ++i) {
    gravity.addSample(i * 10 * kMs, Eigen::Vector3d(noise(rng), -kG + noise(rng), noise(rng)));
  }
  const auto up = gravity.upInCamera(0, 990 * kMs);
  ASSERT_TRUE(up.has_value());
  EXPECT_LT(angleDeg(*up, -Eigen::Vector3d::UnitY()), 0.2);
  EXPECT_NEAR(up->norm(), 1.0, 1e-12);
  const GravityEstimate e = gravity.estimate(0, 990 * kMs);
  EXPECT_EQ(e.samples, 100);
  EXPECT_NEAR(e.mean_magnitude_mps2, kG, 0.05);
  EXPECT_LT(e.spread_mps2, 0.2);
  EXPECT_TRUE(e.problem.empty());
  // Only the samples stamped inside the interval (inclusive) count.
  EXPECT_EQ(gravity.estimate(100 * kMs, 190 * kMs).samples, 10);
}

TEST(AccelerometerGravity, RefusesBadMagnitudesSpreadAndTooFewSamples) {
  AccelerometerGravity gravity;
  // A driver publishing g instead of m/s^2.
  for (int i = 0; i < 50; ++i) gravity.addSample(i * kMs, Eigen::Vector3d(0.0, -1.0, 0.0));
  GravityEstimate e = gravity.estimate(0, 49 * kMs);
  EXPECT_FALSE(e.up.has_value());
  EXPECT_NE(e.problem.find("mean specific force 1 m/s^2, expected gravity within [8.8, 10.8]"),
            std::string::npos)
      << e.problem;
  // Free fall / a lift accelerating up hard.
  for (int i = 100; i < 150; ++i) gravity.addSample(i * kMs, Eigen::Vector3d(0.0, -12.5, 0.0));
  EXPECT_FALSE(gravity.upInCamera(100 * kMs, 149 * kMs).has_value());
  // Shaken: the mean is gravity, the samples swing +-6 m/s^2 sideways.
  for (int i = 200; i < 300; ++i) {
    gravity.addSample(i * kMs, Eigen::Vector3d(i % 2 ? 6.0 : -6.0, -kG, 0.0));
  }
  e = gravity.estimate(200 * kMs, 299 * kMs);
  EXPECT_FALSE(e.up.has_value());
  EXPECT_NEAR(e.mean_magnitude_mps2, kG, 1e-9);
  EXPECT_NE(e.problem.find("accelerating hard"), std::string::npos) << e.problem;
  // Too few samples, and none.
  e = gravity.estimate(200 * kMs, 204 * kMs);
  EXPECT_FALSE(e.up.has_value());
  EXPECT_NE(e.problem.find("5 accelerometer samples in the interval, expected >= 10"),
            std::string::npos)
      << e.problem;
  EXPECT_FALSE(gravity.upInCamera(10000 * kMs, 20000 * kMs).has_value());
  // Bad input is an error, not a sample.
  const std::size_t before = gravity.size();
  EXPECT_THROW(gravity.addSample(1, Eigen::Vector3d(NAN, 0, 0)), Error);
  EXPECT_EQ(gravity.size(), before);
  EXPECT_THROW(gravity.estimate(5, 4), Error);
}

TEST(AccelerometerGravity, RingBufferStaysBounded) {
  AccelerometerGravityConfig config;
  config.history_s = 1.0;
  config.max_rate_hz = 100.0;
  AccelerometerGravity gravity(config);
  EXPECT_EQ(gravity.capacity(), 100u);
  for (int i = 0; i < 1000; ++i) gravity.addSample(i * 10 * kMs, Eigen::Vector3d(0, -kG, 0));
  EXPECT_EQ(gravity.size(), 100u);
  EXPECT_EQ(gravity.capacity(), 100u);
  EXPECT_EQ(gravity.estimate(0, 8990 * kMs).samples, 0);     // overwritten
  EXPECT_EQ(gravity.estimate(0, 10000 * kMs).samples, 100);  // the last second
  EXPECT_EQ(gravity.estimate(9000 * kMs, 9990 * kMs).samples, 100);
  gravity.clear();
  EXPECT_EQ(gravity.size(), 0u);
  EXPECT_EQ(gravity.estimate(0, 10000 * kMs).samples, 0);
  // The default keeps 30 s at 1 kHz; absurd configs are refused.
  EXPECT_EQ(AccelerometerGravity().capacity(), 30000u);
  config.max_rate_hz = 1e9;
  EXPECT_THROW(AccelerometerGravity{config}, Error);
  config = AccelerometerGravityConfig();
  config.min_magnitude_mps2 = 11.0;
  EXPECT_NE(config.validate().find("expected 0 < min < max"), std::string::npos);
}

TEST(AccelerometerGravity, InFrameAveragingUndoesTheCameraTurning) {
  // The camera pitches down by 40 degrees over 2 s; in its own frame up moves with it, so a plain
  // average is blurred by ~20 degrees, while rotating each sample into the first camera's frame
  // (by the window's rotations, slerped between frames) recovers up there.
  const Eigen::Vector3d up_C0 = -Eigen::Vector3d::UnitY();
  auto R_C0_C = [](double t_s) {
    return Eigen::Quaterniond(
        Eigen::AngleAxisd(-40.0 * M_PI / 180.0 * t_s / 2.0, Eigen::Vector3d::UnitX()));
  };
  AccelerometerGravity gravity;
  std::mt19937 rng(7);
  std::normal_distribution<double> noise(0.0, 0.3);
  for (int i = 0; i <= 400; ++i) {  // 200 Hz
    const double t = i * 0.005;
    const Eigen::Vector3d f_C =
        R_C0_C(t).inverse() * (kG * up_C0) + Eigen::Vector3d(noise(rng), noise(rng), noise(rng));
    gravity.addSample(static_cast<std::int64_t>(std::llround(t * 1e9)), f_C);
  }
  std::vector<StampedRotation> rotations;
  for (int k = 0; k <= 8; ++k) {  // keyframes every 0.25 s
    rotations.push_back({static_cast<std::int64_t>(k * 250 * kMs), R_C0_C(k * 0.25)});
  }
  const GravityEstimate in_frame = gravity.estimateInFrame(rotations);
  ASSERT_TRUE(in_frame.up.has_value()) << in_frame.problem;
  EXPECT_EQ(in_frame.samples, 401);
  EXPECT_LT(angleDeg(*in_frame.up, up_C0), 0.5);
  const auto plain = gravity.upInCamera(0, 2000 * kMs);
  ASSERT_TRUE(plain.has_value());
  EXPECT_GT(angleDeg(*plain, up_C0), 15.0);
  EXPECT_THROW(gravity.estimateInFrame({rotations.front()}), Error);
  std::swap(rotations[0], rotations[1]);
  EXPECT_THROW(gravity.estimateInFrame(rotations), Error);
}

}  // namespace
}  // namespace carve::geometry
