#include "carve_ros/core/eval/trajectory_metrics.h"

#include <algorithm>
#include <cmath>

#include "carve_ros/core/common/error.h"
#include "carve_ros/core/eval/tum_trajectory.h"
#include "carve_ros/core/geometry/rotation.h"
#include "carve_ros/core/geometry/umeyama.h"

namespace carve::eval {
namespace {

using Pairs = std::vector<std::pair<std::size_t, std::size_t>>;

geometry::Sim3 alignCentres(const Trajectory& gt, const Trajectory& est, const Pairs& pairs,
                            TrajectoryAlignment alignment) {
  if (alignment == TrajectoryAlignment::kNone) return geometry::Sim3::identity();
  Eigen::Matrix3Xd src(3, pairs.size()), dst(3, pairs.size());
  for (std::size_t k = 0; k < pairs.size(); ++k) {
    dst.col(k) = gt[pairs[k].first].T_W_C.translation();
    src.col(k) = est[pairs[k].second].T_W_C.translation();
  }
  const auto S =
      geometry::umeyama(src, dst,
                        alignment == TrajectoryAlignment::kSim3 ? geometry::UmeyamaMode::kSim3
                                                                : geometry::UmeyamaMode::kSe3);
  if (!S) {
    throw Error(
        "trajectory alignment is degenerate (camera centres coincide or are collinear);"
        " use --align none");
  }
  return *S;
}

Pairs associatedOrThrow(const Trajectory& gt, const Trajectory& est, double max_dt_s,
                        std::size_t minimum) {
  const Pairs pairs = associate(gt, est, max_dt_s);
  if (pairs.size() < minimum) {
    throw Error("only " + std::to_string(pairs.size()) + " of " + std::to_string(est.size()) +
                " estimated poses match a ground-truth stamp within " + std::to_string(max_dt_s) +
                " s (need " + std::to_string(minimum) + ")");
  }
  return pairs;
}

}  // namespace

TrajectoryAlignment parseTrajectoryAlignment(const std::string& name) {
  if (name == "sim3") return TrajectoryAlignment::kSim3;
  if (name == "se3") return TrajectoryAlignment::kSe3;
  if (name == "none") return TrajectoryAlignment::kNone;
  throw Error("unknown alignment '" + name + "' (valid: sim3, se3, none)");
}

std::string toString(TrajectoryAlignment alignment) {
  switch (alignment) {
    case TrajectoryAlignment::kSim3:
      return "sim3";
    case TrajectoryAlignment::kSe3:
      return "se3";
    case TrajectoryAlignment::kNone:
      return "none";
  }
  return "?";
}

AteResult computeAte(const Trajectory& gt, const Trajectory& est, TrajectoryAlignment alignment,
                     double max_dt_s) {
  const Pairs pairs =
      associatedOrThrow(gt, est, max_dt_s, alignment == TrajectoryAlignment::kNone ? 1 : 3);
  AteResult result;
  result.S_gt_est = alignCentres(gt, est, pairs, alignment);
  result.scale = result.S_gt_est.scale;
  result.pairs = pairs.size();
  std::vector<double> errors;
  double sum = 0.0, sum_sq = 0.0;
  for (const auto& [i, j] : pairs) {
    const double e =
        (gt[i].T_W_C.translation() - result.S_gt_est.apply(est[j].T_W_C.translation())).norm();
    errors.push_back(e);
    sum += e;
    sum_sq += e * e;
  }
  const double n = static_cast<double>(errors.size());
  result.rmse = std::sqrt(sum_sq / n);
  result.mean = sum / n;
  std::sort(errors.begin(), errors.end());
  const std::size_t mid = errors.size() / 2;
  result.median = errors.size() % 2 ? errors[mid] : 0.5 * (errors[mid - 1] + errors[mid]);
  result.max = errors.back();
  return result;
}

RpeResult computeRpe(const Trajectory& gt, const Trajectory& est, int delta,
                     TrajectoryAlignment alignment, double max_dt_s) {
  if (delta < 1) throw Error("rpe: delta must be >= 1 frame, got " + std::to_string(delta));
  const Pairs pairs =
      associatedOrThrow(gt, est, max_dt_s, alignment == TrajectoryAlignment::kSim3 ? 3 : 2);
  const double scale =
      alignment == TrajectoryAlignment::kSim3 ? alignCentres(gt, est, pairs, alignment).scale : 1.0;
  RpeResult result;
  double sum_t = 0.0, sum_r = 0.0;
  for (std::size_t k = 0; k + delta < pairs.size(); ++k) {
    const auto& a = pairs[k];
    const auto& b = pairs[k + delta];
    const Eigen::Isometry3d gt_rel = gt[a.first].T_W_C.inverse() * gt[b.first].T_W_C;
    Eigen::Isometry3d est_rel = est[a.second].T_W_C.inverse() * est[b.second].T_W_C;
    est_rel.translation() *= scale;
    const Eigen::Isometry3d error = gt_rel.inverse() * est_rel;
    sum_t += error.translation().squaredNorm();
    const double angle = geometry::rotationAngle(error.linear());
    sum_r += angle * angle;
    ++result.pairs;
  }
  if (result.pairs == 0) {
    throw Error("rpe: no pose pairs " + std::to_string(delta) + " frames apart among " +
                std::to_string(pairs.size()) + " associated poses");
  }
  result.trans_rmse = std::sqrt(sum_t / result.pairs);
  result.rot_rmse_deg = std::sqrt(sum_r / result.pairs) * 180.0 / M_PI;
  return result;
}

}  // namespace carve::eval
