#include "carve_ros/core/sim/imu_synthesiser.h"

#include <algorithm>
#include <cmath>
#include <random>
#include <sstream>

#include "carve_ros/core/common/error.h"

namespace carve::sim {

Eigen::Isometry3d ImuSynthesiser::defaultMount() {
  Eigen::Isometry3d T_C_I = Eigen::Isometry3d::Identity();
  // Columns: IMU x (forward) = optical z, IMU y (left) = optical -x, IMU z (up) = optical -y.
  T_C_I.linear() << 0, -1, 0, 0, 0, -1, 1, 0, 0;
  T_C_I.translation() = Eigen::Vector3d(0.03, 0.0, -0.01);
  return T_C_I;
}

std::string ImuSynthesiser::Config::validate() const {
  std::ostringstream error;
  if (!(rate_hz > 0.0 && rate_hz <= 10000.0)) {
    error << "imu rate_hz: expected (0, 10000] Hz, got " << rate_hz;
  } else if (!(accel_noise_mps2 >= 0.0 && std::isfinite(accel_noise_mps2))) {
    error << "imu accel_noise_mps2: expected a standard deviation >= 0, got " << accel_noise_mps2;
  } else if (!(gyro_noise_radps >= 0.0 && std::isfinite(gyro_noise_radps))) {
    error << "imu gyro_noise_radps: expected a standard deviation >= 0, got " << gyro_noise_radps;
  } else if (!(gravity_mps2 > 0.0 && std::isfinite(gravity_mps2))) {
    error << "imu gravity_mps2: expected > 0, got " << gravity_mps2;
  } else if (!(std::abs(up_W.norm() - 1.0) < 1e-6)) {
    error << "imu up_W: expected a unit vector, got " << up_W.transpose();
  } else if (!((T_C_I.linear().transpose() * T_C_I.linear() - Eigen::Matrix3d::Identity()).norm() <
                   1e-6 &&
               T_C_I.linear().determinant() > 0.0 && T_C_I.translation().allFinite())) {
    error << "imu T_C_I: expected a rigid transform";
  }
  return error.str();
}

ImuSynthesiser::ImuSynthesiser(const Config& config) : config_(config) {
  const std::string error = config.validate();
  if (!error.empty()) throw Error(error);
}

std::vector<ImuSample> ImuSynthesiser::synthesise(const std::vector<StampedPose>& poses) const {
  const std::size_t n = poses.size();
  if (n < 3) {
    throw Error("imu synthesis: expected at least 3 poses (for accelerations), got " +
                std::to_string(n));
  }
  std::vector<double> t(n);
  std::vector<Eigen::Vector3d> p(n), a(n);
  std::vector<Eigen::Quaterniond> q(n);
  for (std::size_t k = 0; k < n; ++k) {
    if (k > 0 && poses[k].stamp_ns <= poses[k - 1].stamp_ns) {
      throw Error("imu synthesis: pose stamps must increase, but pose " + std::to_string(k) +
                  " has " + std::to_string(poses[k].stamp_ns) + " ns after " +
                  std::to_string(poses[k - 1].stamp_ns) + " ns");
    }
    t[k] = 1e-9 * static_cast<double>(poses[k].stamp_ns - poses[0].stamp_ns);
    const Eigen::Isometry3d T_W_I = poses[k].T_W_C * config_.T_C_I;
    p[k] = T_W_I.translation();
    q[k] = Eigen::Quaterniond(T_W_I.linear()).normalized();
    if (k > 0 && q[k].dot(q[k - 1]) < 0.0) q[k].coeffs() *= -1.0;  // shortest slerp
  }
  for (std::size_t k = 1; k + 1 < n; ++k) {
    const double h1 = t[k] - t[k - 1], h2 = t[k + 1] - t[k];
    a[k] = 2.0 * ((p[k + 1] - p[k]) / h2 - (p[k] - p[k - 1]) / h1) / (h1 + h2);
  }
  a[0] = a[1];
  a[n - 1] = a[n - 2];

  std::mt19937 random(config_.seed);
  std::normal_distribution<double> accel_noise(0.0, 1.0), gyro_noise(0.0, 1.0);
  const Eigen::Vector3d reaction_W = config_.gravity_mps2 * config_.up_W;
  std::vector<ImuSample> samples;
  const double period_s = 1.0 / config_.rate_hz;
  std::size_t k = 0;
  for (std::int64_t j = 0;; ++j) {
    const double time_s = j * period_s;
    if (time_s > t[n - 1] + 1e-12) break;
    while (k + 2 < n && time_s >= t[k + 1]) ++k;
    const double u = std::clamp((time_s - t[k]) / (t[k + 1] - t[k]), 0.0, 1.0);
    const Eigen::Quaterniond q_W_I = q[k].slerp(u, q[k + 1]);
    const Eigen::Vector3d a_W = (1.0 - u) * a[k] + u * a[k + 1];
    const Eigen::AngleAxisd delta(q[k].conjugate() * q[k + 1]);

    ImuSample sample;
    sample.stamp_ns = poses[0].stamp_ns + std::llround(time_s * 1e9);
    sample.linear_acceleration_I =
        q_W_I.conjugate() * ((config_.include_motion ? a_W : Eigen::Vector3d::Zero()) + reaction_W);
    sample.angular_velocity_I = delta.axis() * (delta.angle() / (t[k + 1] - t[k]));
    if (config_.accel_noise_mps2 > 0.0) {
      for (int i = 0; i < 3; ++i) {
        sample.linear_acceleration_I[i] += config_.accel_noise_mps2 * accel_noise(random);
      }
    }
    if (config_.gyro_noise_radps > 0.0) {
      for (int i = 0; i < 3; ++i) {
        sample.angular_velocity_I[i] += config_.gyro_noise_radps * gyro_noise(random);
      }
    }
    samples.push_back(sample);
  }
  return samples;
}

}  // namespace carve::sim
