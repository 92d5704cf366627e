#pragma once

#include <string>

#include <Eigen/Core>

#include "carve_ros/core/geometry/robust_loss.h"
#include "carve_ros/core/geometry/sim3.h"
#include "carve_ros/core/geometry/umeyama.h"

namespace carve::geometry {

// Iteratively reweighted Umeyama. Each iteration scores the 3D residual norms r_i, sets the
// robust scale sigma = 1.4826 * median(r) (MAD, floored), weights w_i = prior_i *
// robustWeight(loss, r_i, loss_scale_k * sigma) and re-solves the closed form.
struct RobustSim3Config {
  UmeyamaMode mode = UmeyamaMode::kSim3;
  RobustLoss loss = RobustLoss::kGemanMcClure;
  int max_iterations = 10;
  double loss_scale_k = 2.0;  // c = k * sigma
  double inlier_k = 3.0;      // inlier: r <= inlier_k * sigma (reported, not used for weights)
  double convergence = 1e-9;  // stop when the parameters move less than this (relative)

  std::string validate() const;
};

struct RobustSim3Result {
  bool ok = false;
  Sim3 transform;
  int iterations = 0;
  double sigma = 0.0;       // final robust residual scale
  double inlier_rms = 0.0;  // RMS residual over inliers
  int inliers = 0;
  Eigen::VectorXd weights;  // final robust weights (without the prior), per correspondence
  Eigen::VectorXd residuals;
};

// Starts from `initial` (in kFixedScale mode its scale is kept). Throws carve::Error on an
// invalid config or mismatched sizes.
RobustSim3Result robustUmeyama(const Eigen::Matrix3Xd& src, const Eigen::Matrix3Xd& dst,
                               const Eigen::VectorXd& prior_weights, const Sim3& initial,
                               const RobustSim3Config& config);

// Starts from the plain weighted closed form (scale 1 for kFixedScale).
RobustSim3Result robustUmeyama(const Eigen::Matrix3Xd& src, const Eigen::Matrix3Xd& dst,
                               const Eigen::VectorXd& prior_weights,
                               const RobustSim3Config& config);

}  // namespace carve::geometry
