#include "carve_ros/core/sim/camera_path.h"

#include <algorithm>
#include <cmath>
#include <sstream>

#include "carve_ros/core/common/error.h"

namespace carve::sim {
namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr int kTableSize = 4097;

// Periods of the sway terms (s), mutually incommensurate so the motion does not look looped.
constexpr double kBobPeriod_s = 2.7;
constexpr double kYawPeriod_s = 6.1;
constexpr double kPitchPeriod_s = 8.3;
constexpr double kRollPeriod_s = 4.9;

double wave(double time_s, double period_s) { return std::sin(2.0 * kPi * time_s / period_s); }

}  // namespace

std::string CameraPath::Config::validate() const {
  std::ostringstream error;
  if (!(speed_mps >= 0.0 && std::isfinite(speed_mps))) {
    error << "camera path speed_mps: expected >= 0, got " << speed_mps;
  } else if (!(radii_m.x() > 0.0 && radii_m.y() > 0.0)) {
    error << "camera path radii_m: expected both > 0, got " << radii_m.transpose();
  } else if (!std::isfinite(height_m)) {
    error << "camera path height_m: expected a finite height, got " << height_m;
  } else if (!std::isfinite(tilt_rad) || !std::isfinite(roll_rad)) {
    error << "camera path tilt_rad / roll_rad: expected finite angles, got " << tilt_rad << " / "
          << roll_rad;
  }
  return error.str();
}

CameraPath::CameraPath(const Config& config) : config_(config) {
  const std::string error = config.validate();
  if (!error.empty()) throw Error(error);
  // Cumulative arc length by Simpson's rule on each table interval.
  arc_length_m_.resize(kTableSize);
  arc_length_m_[0] = 0.0;
  const double ds = 2.0 * kPi / (kTableSize - 1);
  for (int i = 1; i < kTableSize; ++i) {
    const double s0 = (i - 1) * ds;
    const double speed =
        tangent(s0).norm() + 4.0 * tangent(s0 + 0.5 * ds).norm() + tangent(s0 + ds).norm();
    arc_length_m_[i] = arc_length_m_[i - 1] + speed * ds / 6.0;
  }
}

Eigen::Vector2d CameraPath::curve(double s) const {
  const Eigen::Vector2d& r = config_.radii_m;
  if (config_.kind == PathKind::kOrbit) {
    return config_.centre_m + Eigen::Vector2d(r.x() * std::cos(s), r.y() * std::sin(s));
  }
  if (config_.kind == PathKind::kLine) {
    // From -r.x to +r.x over s in [0, 2 pi]; parameterAt stops it there.
    return config_.centre_m + Eigen::Vector2d(r.x() * (s / kPi - 1.0), 0.0);
  }
  // Lemniscate of Gerono: a figure eight crossing the centre.
  return config_.centre_m + Eigen::Vector2d(r.x() * std::sin(s), r.y() * std::sin(s) * std::cos(s));
}

Eigen::Vector2d CameraPath::tangent(double s) const {
  const Eigen::Vector2d& r = config_.radii_m;
  if (config_.kind == PathKind::kOrbit) {
    return Eigen::Vector2d(-r.x() * std::sin(s), r.y() * std::cos(s));
  }
  if (config_.kind == PathKind::kLine) return Eigen::Vector2d(r.x() / kPi, 0.0);
  return Eigen::Vector2d(r.x() * std::cos(s), r.y() * std::cos(2.0 * s));
}

double CameraPath::parameterAt(double distance_m) const {
  const double lap = lapLength_m();
  if (config_.kind == PathKind::kLine) {
    // One pass only: a line that wrapped would jump back to its start.
    return 2.0 * kPi * std::min(distance_m, lap) / lap;
  }
  const double laps = std::floor(distance_m / lap);
  const double d = distance_m - laps * lap;
  const auto it = std::upper_bound(arc_length_m_.begin(), arc_length_m_.end(), d);
  const auto i = std::clamp<std::ptrdiff_t>(it - arc_length_m_.begin(), 1, kTableSize - 1);
  const double d0 = arc_length_m_[i - 1], d1 = arc_length_m_[i];
  const double frac = d1 > d0 ? (d - d0) / (d1 - d0) : 0.0;
  const double ds = 2.0 * kPi / (kTableSize - 1);
  return 2.0 * kPi * laps + (i - 1 + frac) * ds;
}

Eigen::Isometry3d CameraPath::T_W_C(double time_s) const {
  const double s = parameterAt(config_.speed_mps * time_s);
  const Eigen::Vector2d xy = curve(s);
  const double z = config_.height_m + config_.bob_m * wave(time_s, kBobPeriod_s);

  // Orbit: look in across the room centre; figure eight and line: look along the motion.
  double heading;
  if (config_.kind == PathKind::kOrbit) {
    const Eigen::Vector2d in = config_.centre_m - xy;
    heading = std::atan2(in.y() / config_.radii_m.y(), in.x() / config_.radii_m.x());
  } else {
    const Eigen::Vector2d t = tangent(s);
    heading = std::atan2(t.y(), t.x());
  }
  const double yaw = heading + config_.yaw_sway_rad * wave(time_s, kYawPeriod_s);
  const double pitch = config_.pitch_rad + config_.pitch_sway_rad * wave(time_s, kPitchPeriod_s);
  const double roll = config_.roll_sway_rad * wave(time_s, kRollPeriod_s);

  // Body frame (x forward, y left, z up) from yaw-pitch-roll, then body -> optical axes.
  const Eigen::Matrix3d R_W_B = (Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitZ()) *
                                 Eigen::AngleAxisd(-pitch, Eigen::Vector3d::UnitY()) *
                                 Eigen::AngleAxisd(roll, Eigen::Vector3d::UnitX()))
                                    .toRotationMatrix();
  // Columns: optical x = body -y (right), optical y = body -z (down), optical z = body x.
  Eigen::Matrix3d R_B_C;
  R_B_C << 0, 0, 1, -1, 0, 0, 0, -1, 0;
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  // The fixed mount: pitch down (optical z towards +y) about x, then roll about z.
  const Eigen::Matrix3d R_C_mount =
      (Eigen::AngleAxisd(-config_.tilt_rad, Eigen::Vector3d::UnitX()) *
       Eigen::AngleAxisd(config_.roll_rad, Eigen::Vector3d::UnitZ()))
          .toRotationMatrix();
  T.linear() = R_W_B * R_B_C * R_C_mount;
  T.translation() = Eigen::Vector3d(xy.x(), xy.y(), z);
  return T;
}

}  // namespace carve::sim
