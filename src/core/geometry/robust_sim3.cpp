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
  if (iteration_sample < 0) {
    why << "iteration_sample must be >= 0, got " << iteration_sample << "; ";
  }
  if (full_iterations < 1) why << "full_iterations must be >= 1, got " << full_iterations << "; ";
  return why.str();
}

namespace {

using Points = Eigen::Ref<const Eigen::Matrix3Xd>;

// Residual norms |dst_i - S(src_i)| into r, for every stride-th i.
void scoreResiduals(const Points& src, const Points& dst, const Sim3& S, Eigen::Index stride,
                    double* r) {
  const Eigen::Matrix3d A = S.scale * S.R;
  const Eigen::Vector3d t = S.t;
  for (Eigen::Index i = 0; i < src.cols(); i += stride) {
    r[i] = (dst.col(i) - (A * src.col(i) + t)).norm();
  }
}

// MAD scale of the residual norms among the correspondences that carry prior weight (those of
// every stride-th one), floored so that exact data does not divide by zero.
double robustSigma(const double* residuals, Eigen::Index n, Eigen::Index stride,
                   const Eigen::Ref<const Eigen::VectorXd>& prior, double floor_sigma,
                   std::vector<double>* sample) {
  // A scale needs no more than ~10k samples; a regular subsample keeps IRLS linear and cheap.
  const Eigen::Index step = stride * std::max<Eigen::Index>(1, n / stride / 10000);
  std::vector<double>& r = *sample;
  r.resize(static_cast<std::size_t>((n + step - 1) / step));
  std::size_t count = 0;
  for (Eigen::Index i = 0; i < n; i += step) {
    r[count] = residuals[i];
    count += prior[i] > 0.0 ? 1 : 0;
  }
  r.resize(count);
  if (r.empty()) return floor_sigma;
  const double sigma = 1.4826 * medianInPlace(r);
  return std::isfinite(sigma) ? std::max(sigma, floor_sigma) : floor_sigma;
}

double parameterChange(const Sim3& a, const Sim3& b, double extent) {
  return std::abs(std::log(a.scale / b.scale)) + (a.R - b.R).norm() +
         (a.t - b.t).norm() / std::max(extent, 1e-300);
}

}  // namespace

RobustSim3Result robustUmeyama(const Points& src, const Points& dst,
                               const Eigen::Ref<const Eigen::VectorXd>& prior_weights,
                               const Sim3& initial, const RobustSim3Config& config,
                               RobustSim3Workspace* workspace) {
  if (const std::string err = config.validate(); !err.empty()) {
    throw Error("RobustSim3Config: " + err);
  }
  if (src.cols() != dst.cols() || prior_weights.size() != src.cols()) {
    std::ostringstream why;
    why << "robustUmeyama: expected src, dst and weights of one size, got " << src.cols() << ", "
        << dst.cols() << " and " << prior_weights.size();
    throw Error(why.str());
  }
  const Eigen::Index n = src.cols();
  RobustSim3Workspace& ws = *workspace;
  ws.residuals.resize(static_cast<std::size_t>(n));
  ws.weights.resize(static_cast<std::size_t>(n));
  double* const residuals = ws.residuals.data();
  double* const robust = ws.weights.data();

  RobustSim3Result result;
  result.transform = initial;
  // The data's means: the reference points of the one-pass sums, and (dst) the extent. A floor
  // relative to the extent keeps exact correspondences well-posed.
  Eigen::Vector3d c_src = Eigen::Vector3d::Zero();
  Eigen::Vector3d c_dst = Eigen::Vector3d::Zero();
  double extent = 0.0;
  if (n > 0) {
    c_src = src.rowwise().mean();
    c_dst = dst.rowwise().mean();
    extent = std::sqrt((dst.colwise() - c_dst).squaredNorm() / static_cast<double>(n));
  }
  const double floor_sigma = 1e-9 * extent + 1e-300;

  // IRLS steps on every stride-th correspondence, until converged or the closed form fails.
  const auto iterate = [&](Eigen::Index stride, int iterations) {
    for (int it = 0; it < iterations; ++it) {
      scoreResiduals(src, dst, result.transform, stride, residuals);
      const double sigma =
          robustSigma(residuals, n, stride, prior_weights, floor_sigma, &ws.sample);
      const double c = config.loss_scale_k * sigma;
      // The weights and the closed form's sums in one pass.
      UmeyamaSums sums;
      for (Eigen::Index i = 0; i < n; i += stride) {
        const double prior = prior_weights[i];
        if (!(prior > 0.0)) continue;
        const double w = prior * robustWeight(config.loss, residuals[i], c);
        if (!(w > 0.0)) continue;
        sums.add(w, src.col(i) - c_src, dst.col(i) - c_dst);
      }
      const auto next = umeyamaFromSums(sums, c_src, c_dst, config.mode, result.transform.scale);
      ++result.iterations;
      if (!next) return;
      const double change = parameterChange(*next, result.transform, extent);
      result.transform = *next;
      result.ok = true;
      if (change < config.convergence) return;
    }
  };
  const Eigen::Index sample_stride =
      config.iteration_sample > 0 ? n / config.iteration_sample : Eigen::Index{1};
  if (sample_stride >= 2) {
    // A subsample settles the weights, all correspondences the final steps.
    iterate(sample_stride, config.max_iterations);
    iterate(1, config.full_iterations);
  } else {
    iterate(1, config.max_iterations);
  }

  scoreResiduals(src, dst, result.transform, 1, residuals);
  result.sigma = robustSigma(residuals, n, 1, prior_weights, floor_sigma, &ws.sample);
  const double c = config.loss_scale_k * result.sigma;
  const double inlier_r = config.inlier_k * result.sigma;
  double sum_sq = 0.0;
  for (Eigen::Index i = 0; i < n; ++i) {
    robust[i] = robustWeight(config.loss, residuals[i], c);
    if (prior_weights[i] > 0.0 && residuals[i] <= inlier_r) {
      ++result.inliers;
      sum_sq += residuals[i] * residuals[i];
    }
  }
  result.inlier_rms = result.inliers > 0 ? std::sqrt(sum_sq / result.inliers) : 0.0;
  return result;
}

RobustSim3Result robustUmeyama(const Eigen::Matrix3Xd& src, const Eigen::Matrix3Xd& dst,
                               const Eigen::VectorXd& prior_weights, const Sim3& initial,
                               const RobustSim3Config& config) {
  RobustSim3Workspace ws;
  RobustSim3Result result = robustUmeyama(src, dst, prior_weights, initial, config, &ws);
  result.weights = Eigen::Map<const Eigen::VectorXd>(ws.weights.data(), src.cols());
  result.residuals = Eigen::Map<const Eigen::VectorXd>(ws.residuals.data(), src.cols());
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
