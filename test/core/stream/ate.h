#pragma once

#include <cmath>
#include <vector>

#include <Eigen/Core>

#include "carve_ros/core/geometry/umeyama.h"

namespace carve::stream::testing {

// ATE RMSE of camera centres after aligning `est` to `gt` (Sim(3) when with_scale, else SE(3)),
// as in the TUM benchmark's evaluate_ate. Returns NaN when the alignment is degenerate.
inline double ateRmse(const std::vector<Eigen::Vector3d>& est,
                      const std::vector<Eigen::Vector3d>& gt, bool with_scale = true,
                      double* scale_out = nullptr) {
  const int n = static_cast<int>(est.size());
  Eigen::Matrix3Xd a(3, n), b(3, n);
  for (int i = 0; i < n; ++i) {
    a.col(i) = est[i];
    b.col(i) = gt[i];
  }
  const auto S = geometry::umeyama(
      a, b, with_scale ? geometry::UmeyamaMode::kSim3 : geometry::UmeyamaMode::kSe3);
  if (!S) return std::nan("");
  if (scale_out) *scale_out = S->scale;
  double sum = 0.0;
  for (int i = 0; i < n; ++i) sum += (b.col(i) - S->apply(a.col(i))).squaredNorm();
  return std::sqrt(sum / n);
}

}  // namespace carve::stream::testing
