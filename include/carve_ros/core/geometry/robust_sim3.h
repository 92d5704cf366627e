#pragma once

#include <string>
#include <vector>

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
  // Large problems: with at least twice this many correspondences the iterations run on a
  // regular subsample of about this many (every k-th), then up to full_iterations more on all
  // of them (0: every iteration on all).
  int iteration_sample = 0;
  int full_iterations = 2;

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

// Scratch memory of robustUmeyama. Kept across calls, a fit no larger than an earlier one
// allocates nothing (streaming fits ~50k correspondences per window; fresh buffers fault pages).
struct RobustSim3Workspace {
  std::vector<double> residuals;  // after a call: the final residual per correspondence
  std::vector<double> weights;    // after a call: the final robust weights (without the prior)
  std::vector<double> sample;     // the MAD scale's subsample
};

// The fit below on views of the data; the per-correspondence residuals and weights land in
// workspace->residuals / weights (n each), result.residuals / weights stay empty. Throws as below.
RobustSim3Result robustUmeyama(const Eigen::Ref<const Eigen::Matrix3Xd>& src,
                               const Eigen::Ref<const Eigen::Matrix3Xd>& dst,
                               const Eigen::Ref<const Eigen::VectorXd>& prior_weights,
                               const Sim3& initial, const RobustSim3Config& config,
                               RobustSim3Workspace* workspace);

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
