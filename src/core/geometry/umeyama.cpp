#include "carve_ros/core/geometry/umeyama.h"

#include <algorithm>
#include <sstream>

#include <Eigen/SVD>

#include "carve_ros/core/common/error.h"

namespace carve::geometry {

namespace {

// The closed form from the weighted means, covariance (dst x src) and source variance.
std::optional<Sim3> solveClosedForm(const Eigen::Matrix3d& cov, double var_src,
                                    const Eigen::Vector3d& mu_src, const Eigen::Vector3d& mu_dst,
                                    UmeyamaMode mode, double fixed_scale) {
  if (!(var_src > 1e-300)) return std::nullopt;
  Eigen::JacobiSVD<Eigen::Matrix3d> svd(cov, Eigen::ComputeFullU | Eigen::ComputeFullV);
  const Eigen::Vector3d d = svd.singularValues();
  // Collinear (or coincident) sources leave the rotation about their line undetermined.
  if (!(d[1] > 1e-12 * std::max(d[0], 1e-300))) return std::nullopt;
  Eigen::Vector3d s_diag(1.0, 1.0, 1.0);
  if (svd.matrixU().determinant() * svd.matrixV().determinant() < 0.0) s_diag[2] = -1.0;

  Sim3 result;
  result.R = svd.matrixU() * s_diag.asDiagonal() * svd.matrixV().transpose();
  switch (mode) {
    case UmeyamaMode::kSim3:
      result.scale = d.dot(s_diag) / var_src;
      break;
    case UmeyamaMode::kSe3:
      result.scale = 1.0;
      break;
    case UmeyamaMode::kFixedScale:
      result.scale = fixed_scale;
      break;
  }
  if (!(result.scale > 0.0)) return std::nullopt;
  result.t = mu_dst - result.scale * (result.R * mu_src);
  return result;
}

}  // namespace

std::optional<Sim3> umeyama(const Eigen::Matrix3Xd& src, const Eigen::Matrix3Xd& dst,
                            const Eigen::VectorXd& weights, UmeyamaMode mode, double fixed_scale) {
  if (src.cols() != dst.cols() || weights.size() != src.cols()) {
    std::ostringstream why;
    why << "umeyama: expected src, dst and weights of one size, got " << src.cols() << ", "
        << dst.cols() << " and " << weights.size();
    throw Error(why.str());
  }
  int used = 0;
  double total = 0.0;
  Eigen::Vector3d mu_src = Eigen::Vector3d::Zero();
  Eigen::Vector3d mu_dst = Eigen::Vector3d::Zero();
  for (Eigen::Index i = 0; i < src.cols(); ++i) {
    const double w = weights[i];
    if (!(w > 0.0)) continue;
    ++used;
    total += w;
    mu_src += w * src.col(i);
    mu_dst += w * dst.col(i);
  }
  if (used < 3 || !(total > 0.0)) return std::nullopt;
  mu_src /= total;
  mu_dst /= total;

  Eigen::Matrix3d cov = Eigen::Matrix3d::Zero();
  double var_src = 0.0;
  for (Eigen::Index i = 0; i < src.cols(); ++i) {
    const double w = weights[i];
    if (!(w > 0.0)) continue;
    const Eigen::Vector3d a = src.col(i) - mu_src;
    const Eigen::Vector3d b = dst.col(i) - mu_dst;
    cov += w * b * a.transpose();
    var_src += w * a.squaredNorm();
  }
  cov /= total;
  var_src /= total;

  return solveClosedForm(cov, var_src, mu_src, mu_dst, mode, fixed_scale);
}

std::optional<Sim3> umeyamaFromSums(const UmeyamaSums& sums, const Eigen::Vector3d& c_src,
                                    const Eigen::Vector3d& c_dst, UmeyamaMode mode,
                                    double fixed_scale) {
  if (sums.used < 3 || !(sums.total > 0.0)) return std::nullopt;
  const Eigen::Vector3d mu_a = sums.src / sums.total;
  const Eigen::Vector3d mu_b = sums.dst / sums.total;
  const Eigen::Matrix3d cov = sums.cross / sums.total - mu_b * mu_a.transpose();
  const double var_src = sums.src_sq / sums.total - mu_a.squaredNorm();
  return solveClosedForm(cov, var_src, c_src + mu_a, c_dst + mu_b, mode, fixed_scale);
}

std::optional<Sim3> umeyama(const Eigen::Matrix3Xd& src, const Eigen::Matrix3Xd& dst,
                            UmeyamaMode mode) {
  return umeyama(src, dst, Eigen::VectorXd::Ones(src.cols()), mode);
}

}  // namespace carve::geometry
