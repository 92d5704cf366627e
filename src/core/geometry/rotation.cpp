#include "carve_ros/core/geometry/rotation.h"

#include <algorithm>
#include <cmath>
#include <sstream>

#include <Eigen/SVD>

#include "carve_ros/core/common/error.h"

namespace carve::geometry {

Eigen::Matrix3d nearestRotation(const Eigen::Matrix3d& M) {
  Eigen::JacobiSVD<Eigen::Matrix3d> svd(M, Eigen::ComputeFullU | Eigen::ComputeFullV);
  Eigen::Vector3d s(1.0, 1.0, 1.0);
  if (svd.matrixU().determinant() * svd.matrixV().determinant() < 0.0) s[2] = -1.0;
  return svd.matrixU() * s.asDiagonal() * svd.matrixV().transpose();
}

double rotationAngle(const Eigen::Matrix3d& R) {
  // atan2 of (sin, cos) stays accurate near 0 and pi, unlike acos of the trace.
  const Eigen::Vector3d axis(R(2, 1) - R(1, 2), R(0, 2) - R(2, 0), R(1, 0) - R(0, 1));
  const double sin_theta = 0.5 * axis.norm();
  const double cos_theta = 0.5 * (R.trace() - 1.0);
  return std::atan2(sin_theta, cos_theta);
}

double rotationDistance(const Eigen::Matrix3d& A, const Eigen::Matrix3d& B) {
  return rotationAngle(A.transpose() * B);
}

Eigen::Matrix3d rotationFromAxisAngle(const Eigen::Vector3d& axis_angle) {
  const double angle = axis_angle.norm();
  if (angle < 1e-300) return Eigen::Matrix3d::Identity();
  return Eigen::AngleAxisd(angle, axis_angle / angle).toRotationMatrix();
}

Eigen::Vector3d axisAngleFromRotation(const Eigen::Matrix3d& R) {
  const Eigen::AngleAxisd aa(nearestRotation(R));
  return aa.angle() * aa.axis();
}

Eigen::Quaterniond quaternionFromXYZW(const Eigen::Vector4d& xyzw) {
  Eigen::Quaterniond q(xyzw[3], xyzw[0], xyzw[1], xyzw[2]);
  const double n = q.norm();
  if (!(n > 0.0)) throw Error("quaternionFromXYZW: expected a non-zero quaternion, got zero");
  q.coeffs() /= n;
  if (q.w() < 0.0) q.coeffs() *= -1.0;
  return q;
}

Eigen::Vector4d quaternionToXYZW(const Eigen::Quaterniond& q_in) {
  Eigen::Quaterniond q = q_in.normalized();
  if (q.w() < 0.0) q.coeffs() *= -1.0;
  return Eigen::Vector4d(q.x(), q.y(), q.z(), q.w());
}

Eigen::Matrix3d averageRotations(const std::vector<Eigen::Matrix3d>& rotations,
                                 const std::vector<double>& weights) {
  if (rotations.empty() || rotations.size() != weights.size()) {
    std::ostringstream why;
    why << "averageRotations: expected a non-empty list with one weight each, got "
        << rotations.size() << " rotations and " << weights.size() << " weights";
    throw Error(why.str());
  }
  Eigen::Matrix3d sum = Eigen::Matrix3d::Zero();
  for (std::size_t i = 0; i < rotations.size(); ++i)
    sum += std::max(weights[i], 0.0) * rotations[i];
  if (sum.isZero(0.0)) return rotations.front();
  return nearestRotation(sum);
}

Eigen::Isometry3d poseFromCameraFromWorld(const Eigen::Matrix<double, 3, 4>& T_C_W) {
  const Eigen::Matrix3d R_C_W = nearestRotation(T_C_W.leftCols<3>());
  Eigen::Isometry3d T_W_C = Eigen::Isometry3d::Identity();
  T_W_C.linear() = R_C_W.transpose();
  T_W_C.translation() = -(R_C_W.transpose() * T_C_W.col(3));
  return T_W_C;
}

Eigen::Matrix<double, 3, 4> cameraFromWorldFromPose(const Eigen::Isometry3d& T_W_C) {
  const Eigen::Isometry3d T_C_W = T_W_C.inverse();
  Eigen::Matrix<double, 3, 4> M;
  M.leftCols<3>() = T_C_W.linear();
  M.col(3) = T_C_W.translation();
  return M;
}

}  // namespace carve::geometry
