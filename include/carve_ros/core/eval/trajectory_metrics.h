#pragma once

#include <string>

#include "carve_ros/core/common/trajectory.h"
#include "carve_ros/core/geometry/sim3.h"

namespace carve::eval {

// How an estimated trajectory is brought into the ground truth's frame before scoring:
// Umeyama on associated camera centres with scale (monocular / window-normalised), rigid only
// (the TUM benchmark's Horn alignment), or as it is.
enum class TrajectoryAlignment { kSim3, kSe3, kNone };
TrajectoryAlignment parseTrajectoryAlignment(const std::string& name);  // "sim3|se3|none"
std::string toString(TrajectoryAlignment alignment);

struct AteResult {
  double rmse = 0.0;  // metres, of || p_gt - S * p_est || over associated pairs
  double mean = 0.0;
  double median = 0.0;
  double max = 0.0;
  double scale = 1.0;  // of S (1 unless kSim3)
  std::size_t pairs = 0;
  geometry::Sim3 S_gt_est;  // the alignment applied
};

// Absolute trajectory error (TUM evaluate_ate / evo APE, translation part). Throws carve::Error
// when fewer than 3 poses associate (or the alignment is degenerate).
AteResult computeAte(const Trajectory& gt, const Trajectory& est,
                     TrajectoryAlignment alignment = TrajectoryAlignment::kSim3,
                     double max_dt_s = 0.02);

struct RpeResult {
  double trans_rmse = 0.0;    // metres
  double rot_rmse_deg = 0.0;  // degrees
  std::size_t pairs = 0;
};

// Relative pose error over `delta` frames (TUM evaluate_rpe / evo RPE): for associated pose
// pairs k and k+delta, E = (G_k^-1 G_{k+delta})^-1 (P_k^-1 P_{k+delta}); RMSE of |t(E)| and of
// angle(E). Alignment only matters through its scale (kSim3 scales the estimate's relative
// motions; rigid alignment cancels). Throws carve::Error when no pair is `delta` apart.
RpeResult computeRpe(const Trajectory& gt, const Trajectory& est, int delta = 1,
                     TrajectoryAlignment alignment = TrajectoryAlignment::kSim3,
                     double max_dt_s = 0.02);

}  // namespace carve::eval
