#pragma once

#include <optional>

#include <Eigen/Core>

#include "carve_ros/core/geometry/sim3.h"

namespace carve::geometry {

// What the closed form estimates: a full similarity, a rigid motion (scale 1), or a rigid
// motion under a scale fixed by the caller (e.g. from a median depth ratio).
enum class UmeyamaMode { kSim3, kSe3, kFixedScale };

// Weighted closed-form alignment (Umeyama 1991): minimises
//   sum_i w_i * || dst_i - (s R src_i + t) ||^2
// over R in SO(3), t and (kSim3) s. src/dst are 3xN, weights N (>= 0). In kFixedScale mode the
// scale is `fixed_scale`. Returns nullopt when the problem is degenerate (fewer than 3 points
// with weight, total weight 0, all source points coincide, or points collinear).
std::optional<Sim3> umeyama(const Eigen::Matrix3Xd& src, const Eigen::Matrix3Xd& dst,
                            const Eigen::VectorXd& weights, UmeyamaMode mode = UmeyamaMode::kSim3,
                            double fixed_scale = 1.0);

// Weighted sums of correspondences about fixed reference points (a = src - c_src,
// b = dst - c_dst), gathered in one pass: the closed form needs nothing else. References near the
// means keep the one-pass covariance as exact as the centred two-pass one.
struct UmeyamaSums {
  int used = 0;                                     // correspondences with weight > 0
  double total = 0.0;                               // sum w
  Eigen::Vector3d src = Eigen::Vector3d::Zero();    // sum w a
  Eigen::Vector3d dst = Eigen::Vector3d::Zero();    // sum w b
  Eigen::Matrix3d cross = Eigen::Matrix3d::Zero();  // sum w b a^T
  double src_sq = 0.0;                              // sum w |a|^2

  // Adds one correspondence; callers skip weights that are not > 0, as umeyama() does.
  void add(double w, const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
    ++used;
    total += w;
    src += w * a;
    dst += w * b;
    cross.noalias() += (w * b) * a.transpose();
    src_sq += w * a.squaredNorm();
  }
};

// umeyama() from such sums and their reference points; nullopt in the same degenerate cases.
std::optional<Sim3> umeyamaFromSums(const UmeyamaSums& sums, const Eigen::Vector3d& c_src,
                                    const Eigen::Vector3d& c_dst,
                                    UmeyamaMode mode = UmeyamaMode::kSim3,
                                    double fixed_scale = 1.0);

// Unweighted convenience overload.
std::optional<Sim3> umeyama(const Eigen::Matrix3Xd& src, const Eigen::Matrix3Xd& dst,
                            UmeyamaMode mode = UmeyamaMode::kSim3);

}  // namespace carve::geometry
