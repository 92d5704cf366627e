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

// Unweighted convenience overload.
std::optional<Sim3> umeyama(const Eigen::Matrix3Xd& src, const Eigen::Matrix3Xd& dst,
                            UmeyamaMode mode = UmeyamaMode::kSim3);

}  // namespace carve::geometry
