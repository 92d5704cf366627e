#pragma once

#include <random>

#include <Eigen/Core>

#include "carve_ros/core/geometry/rotation.h"
#include "carve_ros/core/geometry/sim3.h"

namespace carve::geometry::testing {

inline Sim3 randomSim3(std::mt19937& rng, double max_angle_rad = 3.0, double max_t = 5.0,
                       double min_log_s = -1.0, double max_log_s = 1.0) {
  std::normal_distribution<double> n(0.0, 1.0);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  Eigen::Vector3d axis(n(rng), n(rng), n(rng));
  axis.normalize();
  Sim3 s;
  s.R = rotationFromAxisAngle(axis * (max_angle_rad * u(rng)));
  s.t = Eigen::Vector3d(n(rng), n(rng), n(rng)) * max_t;
  s.scale = std::exp(min_log_s + (max_log_s - min_log_s) * u(rng));
  return s;
}

inline Eigen::Matrix3Xd randomCloud(std::mt19937& rng, int n, double extent = 2.0) {
  std::uniform_real_distribution<double> u(-extent, extent);
  Eigen::Matrix3Xd p(3, n);
  for (int i = 0; i < n; ++i) p.col(i) = Eigen::Vector3d(u(rng), u(rng), u(rng));
  return p;
}

inline Eigen::Matrix3Xd applyAll(const Sim3& S, const Eigen::Matrix3Xd& p) {
  Eigen::Matrix3Xd q(3, p.cols());
  for (Eigen::Index i = 0; i < p.cols(); ++i) q.col(i) = S.apply(p.col(i));
  return q;
}

}  // namespace carve::geometry::testing
