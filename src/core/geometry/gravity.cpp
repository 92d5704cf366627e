#include "carve_ros/core/geometry/gravity.h"

#include <algorithm>
#include <cmath>

#include <Eigen/Eigenvalues>

namespace carve::geometry {
namespace {
// Second-smallest eigenvalue of the mean x x^T below which the x axes are taken not to turn
// enough to fix up on their own (about 8 degrees of yaw spread).
constexpr double kMinTurn = 0.02;
// Horizontal-surface search: up is looked for within kSearchCapDeg of the pose estimate (a
// camera looking 30-40 degrees down, with a little roll, stays inside), as the direction most
// normals lie within kModeConeDeg of.
constexpr double kSearchCapDeg = 45.0;
constexpr double kModeConeDeg = 5.0;
constexpr int kLatticePoints = 4000;
constexpr std::size_t kMaxNormals = 20000;
}  // namespace

Eigen::Vector3d estimateUpFromCameras(const std::vector<Eigen::Isometry3d>& T_W_C) {
  Eigen::Vector3d mean_up = Eigen::Vector3d::Zero();
  for (const auto& T : T_W_C) mean_up -= T.rotation().col(1);
  if (mean_up.norm() < 1e-9) return Eigen::Vector3d::UnitZ();
  mean_up.normalize();
  Eigen::Matrix3d scatter = Eigen::Matrix3d::Zero();
  for (const auto& T : T_W_C) {
    const Eigen::Vector3d x = T.rotation().col(0);
    scatter += x * x.transpose();
  }
  scatter /= static_cast<double>(T_W_C.size());
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> solver(scatter);  // ascending
  Eigen::Vector3d up;
  if (solver.eigenvalues()(1) > kMinTurn) {
    up = solver.eigenvectors().col(0);
  } else {
    // Up is only known to be orthogonal to the (nearly one) x direction: the mean -y, made so.
    const Eigen::Vector3d x = solver.eigenvectors().col(2);
    up = mean_up - mean_up.dot(x) * x;
    if (up.norm() < 1e-9) return mean_up;
  }
  if (up.dot(mean_up) < 0) up = -up;
  return up.normalized();
}

UpRefinement refineUpWithNormals(const Eigen::Vector3d& up,
                                 const std::vector<Eigen::Vector3d>& normals_W, int min_support) {
  UpRefinement result;
  result.up = up.normalized();
  // Subsample: the mode of 20k normals is as clear as that of 100k, at a fifth of the cost.
  const std::size_t step = std::max<std::size_t>(1, normals_W.size() / kMaxNormals);
  std::vector<Eigen::Vector3d> normals;
  for (std::size_t i = 0; i < normals_W.size(); i += step) normals.push_back(normals_W[i]);
  const int needed = static_cast<int>(std::max<std::size_t>(1, min_support / step));
  const double min_cos = std::cos(kModeConeDeg * M_PI / 180.0);
  const double cap_cos = std::cos(kSearchCapDeg * M_PI / 180.0);
  auto support = [&](const Eigen::Vector3d& d) {
    int count = 0;
    for (const auto& n : normals) count += std::abs(n.dot(d)) >= min_cos;
    return count;
  };
  // The fullest direction in the cap, over a Fibonacci lattice of the sphere (~3 degree spacing).
  Eigen::Vector3d best = result.up;
  int best_support = support(best);
  const double golden = M_PI * (3.0 - std::sqrt(5.0));
  for (int i = 0; i < kLatticePoints; ++i) {
    const double z = 1.0 - 2.0 * (i + 0.5) / kLatticePoints;
    const double r = std::sqrt(1.0 - z * z);
    const Eigen::Vector3d d(r * std::cos(golden * i), r * std::sin(golden * i), z);
    if (d.dot(result.up) < cap_cos) continue;
    const int count = support(d);
    if (count > best_support) {
      best = d;
      best_support = count;
    }
  }
  if (best_support < needed) return result;
  // Mean shift within the cone: the centre of the mode, not the nearest lattice point.
  for (int pass = 0; pass < 3; ++pass) {
    Eigen::Vector3d sum = Eigen::Vector3d::Zero();
    int count = 0;
    for (const auto& n : normals) {
      const double c = n.dot(best);
      if (std::abs(c) < min_cos) continue;
      sum += c > 0 ? n : Eigen::Vector3d(-n);
      ++count;
    }
    if (count == 0 || sum.norm() < 1e-9) break;
    best = sum.normalized();
    best_support = count;
  }
  if (best.dot(result.up) < 0) best = -best;
  result.up = best;
  result.supporting_normals = best_support * static_cast<int>(step);
  return result;
}

Eigen::Isometry3d gravityAlignedFrame(const Eigen::Isometry3d& T_W_C, const Eigen::Vector3d& up_W) {
  const Eigen::Vector3d z = up_W.normalized();
  Eigen::Vector3d x = T_W_C.rotation().col(2);  // viewing direction
  x -= x.dot(z) * z;
  if (x.norm() < 1e-6) {  // looking straight up or down: the image's right edge decides
    x = z.cross(Eigen::Vector3d(T_W_C.rotation().col(0))).cross(z);
    if (x.norm() < 1e-6) x = Eigen::Vector3d::UnitX() - z.x() * z;
  }
  x.normalize();
  Eigen::Matrix3d R_W_M;
  R_W_M.col(0) = x;
  R_W_M.col(1) = z.cross(x);
  R_W_M.col(2) = z;
  Eigen::Isometry3d T_W_M = Eigen::Isometry3d::Identity();
  T_W_M.linear() = R_W_M;
  T_W_M.translation() = T_W_C.translation();
  return T_W_M.inverse();
}

}  // namespace carve::geometry
