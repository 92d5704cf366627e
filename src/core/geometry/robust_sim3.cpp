#include "carve_ros/core/geometry/robust_sim3.h"

#include <algorithm>
#include <cmath>
#include <sstream>
#include <vector>

#include "carve_ros/core/common/error.h"
#include "carve_ros/core/geometry/weighted_median.h"

namespace carve::geometry {

std::string RobustSim3Config::validate() const {
  std::ostringstream why;
  if (max_iterations < 1) why << "max_iterations must be >= 1, got " << max_iterations << "; ";
  if (!(loss_scale_k > 0.0)) why << "loss_scale_k must be > 0, got " << loss_scale_k << "; ";
  if (!(inlier_k > 0.0)) why << "inlier_k must be > 0, got " << inlier_k << "; ";
  if (!(convergence >= 0.0)) why << "convergence must be >= 0, got " << convergence << "; ";
  return why.str();
}

namespace {

void scoreResiduals(const Eigen::Matrix3Xd& src, const Eigen::Matrix3Xd& dst, const Sim3& S,
                    Eigen::VectorXd* residuals) {
  residuals->resize(src.cols());
  for (Eigen::Index i = 0; i < src.cols(); ++i) {
    (*residuals)[i] = (dst.col(i) - S.apply(src.col(i))).norm();
  }
}

// MAD scale of the residual norms among the correspondences that carry prior weight, floored
// so that exact data does not divide by zero.
double robustSigma(const Eigen::VectorXd& residuals, const Eigen::VectorXd& prior,
                   double floor_sigma) {
  // A scale needs no more than ~10k samples; a regular subsample keeps IRLS linear and cheap.
  const Eigen::Index step = std::max<Eigen::Index>(1, residuals.size() / 10000);
  std::vector<double> r;
  r.reserve(residuals.size() / step + 1);
  for (Eigen::Index i = 0; i < residuals.size(); i += step) {
    if (prior[i] > 0.0) r.push_back(residuals[i]);
  }
  const double sigma = 1.4826 * median(std::move(r));
  return std::isfinite(sigma) ? std::max(sigma, floor_sigma) : floor_sigma;
}

double parameterChange(const Sim3& a, const Sim3& b, double extent) {
  return std::abs(std::log(a.scale / b.scale)) + (a.R - b.R).norm() +
         (a.t - b.t).norm() / std::max(extent, 1e-300);
}

}  // namespace

RobustSim3Result robustUmeyama(const Eigen::Matrix3Xd& src, const Eigen::Matrix3Xd& dst,
                               const Eigen::VectorXd& prior_weights, const Sim3& initial,
                               const RobustSim3Config& config) {
  if (const std::string err = config.validate(); !err.empty()) {
    throw Error("RobustSim3Config: " + err);
  }
  if (src.cols() != dst.cols() || prior_weights.size() != src.cols()) {
    std::ostringstream why;
    why << "robustUmeyama: expected src, dst and weights of one size, got " << src.cols() << ", "
        << dst.cols() << " and " << prior_weights.size();
    throw Error(why.str());
  }
  RobustSim3Result result;
  result.transform = initial;
  // A floor relative to the data's extent keeps exact correspondences well-posed.
  double extent = 0.0;
  if (dst.cols() > 0) {
    const Eigen::Vector3d mu = dst.rowwise().mean();
    extent = std::sqrt((dst.colwise() - mu).squaredNorm() / static_cast<double>(dst.cols()));
  }
  const double floor_sigma = 1e-9 * extent + 1e-300;

  Eigen::VectorXd residuals;
  Eigen::VectorXd robust(src.cols());
  for (int it = 0; it < config.max_iterations; ++it) {
    scoreResiduals(src, dst, result.transform, &residuals);
    const double sigma = robustSigma(residuals, prior_weights, floor_sigma);
    const double c = config.loss_scale_k * sigma;
    for (Eigen::Index i = 0; i < src.cols(); ++i) {
      robust[i] = robustWeight(config.loss, residuals[i], c);
    }
    const auto next =
        umeyama(src, dst, prior_weights.cwiseProduct(robust), config.mode, result.transform.scale);
    result.iterations = it + 1;
    if (!next) break;
    const double change = parameterChange(*next, result.transform, extent);
    result.transform = *next;
    result.ok = true;
    if (change < config.convergence) break;
  }

  scoreResiduals(src, dst, result.transform, &residuals);
  result.sigma = robustSigma(residuals, prior_weights, floor_sigma);
  const double c = config.loss_scale_k * result.sigma;
  double sum_sq = 0.0;
  for (Eigen::Index i = 0; i < src.cols(); ++i) {
    robust[i] = robustWeight(config.loss, residuals[i], c);
    if (prior_weights[i] > 0.0 && residuals[i] <= config.inlier_k * result.sigma) {
      ++result.inliers;
      sum_sq += residuals[i] * residuals[i];
    }
  }
  result.inlier_rms = result.inliers > 0 ? std::sqrt(sum_sq / result.inliers) : 0.0;
  result.weights = robust;
  result.residuals = residuals;
  return result;
}

RobustSim3Result robustUmeyama(const Eigen::Matrix3Xd& src, const Eigen::Matrix3Xd& dst,
                               const Eigen::VectorXd& prior_weights,
                               const RobustSim3Config& config) {
  const auto start = umeyama(src, dst, prior_weights, config.mode, 1.0);
  if (!start) {
    RobustSim3Result failed;
    return failed;
  }
  return robustUmeyama(src, dst, prior_weights, *start, config);
}

}  // namespace carve::geometry
