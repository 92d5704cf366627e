#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include <Eigen/Geometry>

namespace carve::sim {

// A camera pose at a time, as a dataset's ground truth gives it.
struct StampedPose {
  std::int64_t stamp_ns = 0;
  Eigen::Isometry3d T_W_C = Eigen::Isometry3d::Identity();  // optical frame to world
};

// One reading of the synthetic IMU, in the IMU frame I.
struct ImuSample {
  std::int64_t stamp_ns = 0;
  Eigen::Vector3d linear_acceleration_I = Eigen::Vector3d::Zero();  // specific force, m/s^2
  Eigen::Vector3d angular_velocity_I = Eigen::Vector3d::Zero();     // rad/s
};

// What an IMU rigidly mounted on the camera would read along a camera trajectory: the specific
// force f_I = R_W_I^T (a_W + g up_W), i.e. +9.81 m/s^2 along world up at rest plus the IMU's own
// acceleration, and the body angular velocity.
//
// The trajectory is only known at the poses' stamps (a dataset's frames), so: the IMU's positions
// p_W_I = T_W_C t_C_I at those stamps give its acceleration by second differences (unequal
// spacing allowed), linearly interpolated to the IMU stamps; its orientation is slerped; the
// angular velocity is log(R_k^T R_k+1) / dt, constant over each pose interval. On the built-in
// path with 30 fps poses this is within 0.001 m/s^2 (0.004 deg) of the exact specific force and
// 0.006 rad/s of the angular velocity (imu_synthesiser_test).
// Gaussian noise of accel_noise_mps2 / gyro_noise_radps per axis is added, seeded.
class ImuSynthesiser {
 public:
  struct Config {
    double rate_hz = 200.0;
    double accel_noise_mps2 = 0.02;  // standard deviation per axis
    double gyro_noise_radps = 0.0;   // standard deviation per axis
    std::uint32_t seed = 0;
    double gravity_mps2 = 9.81;
    // false: leave the path's acceleration out (gravity reaction only), as if the camera were
    // at rest in each pose; for tests that want the accelerometer's mean to be exactly up.
    bool include_motion = true;
    Eigen::Vector3d up_W = Eigen::Vector3d::UnitZ();  // the world's up (the built-in scene: +z)
    // IMU frame to camera optical frame. Default: the usual body axes (x forward = optical z,
    // y left = -optical x, z up = -optical y), 3 cm right of and 1 cm behind the optical centre.
    Eigen::Isometry3d T_C_I = defaultMount();
    std::string validate() const;  // empty = ok, else names the field
  };

  static Eigen::Isometry3d defaultMount();

  explicit ImuSynthesiser(const Config& config);  // throws carve::Error if !validate()

  // Samples at stamps first + k / rate_hz up to the last pose's stamp. Throws carve::Error for
  // fewer than 3 poses or stamps that do not increase.
  std::vector<ImuSample> synthesise(const std::vector<StampedPose>& poses) const;

  const Config& config() const { return config_; }

 private:
  Config config_;
};

}  // namespace carve::sim
