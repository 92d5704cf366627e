#include "carve_ros/core/geometry/sim3.h"

#include <cmath>
#include <sstream>

#include "carve_ros/core/common/error.h"

namespace carve::geometry {

Sim3 Sim3::fromIsometry(const Eigen::Isometry3d& T, double scale) {
  Sim3 s;
  s.scale = scale;
  s.R = T.linear();
  s.t = T.translation();
  return s;
}

Sim3 Sim3::fromMatrix(const Eigen::Matrix4d& M) {
  const Eigen::Matrix3d A = M.topLeftCorner<3, 3>();
  const double det = A.determinant();
  std::ostringstream why;
  if (!(det > 0.0) || !M.allFinite()) {
    why << "Sim3::fromMatrix: expected a similarity with positive determinant, got det " << det;
    throw Error(why.str());
  }
  const double scale = std::cbrt(det);
  const Eigen::Matrix3d R = A / scale;
  const double orth_err = (R.transpose() * R - Eigen::Matrix3d::Identity()).norm();
  const double row_err = (M.row(3) - Eigen::RowVector4d(0, 0, 0, 1)).norm();
  if (orth_err > 1e-6 || row_err > 1e-9) {
    why << "Sim3::fromMatrix: expected scale*rotation and last row [0 0 0 1], got orthogonality "
           "error "
        << orth_err << " and last-row error " << row_err;
    throw Error(why.str());
  }
  Sim3 s;
  s.scale = scale;
  s.R = R;
  s.t = M.topRightCorner<3, 1>();
  return s;
}

Sim3 Sim3::compose(const Sim3& other) const {
  Sim3 s;
  s.scale = scale * other.scale;
  s.R = R * other.R;
  s.t = scale * (R * other.t) + t;
  return s;
}

Sim3 Sim3::inverse() const {
  Sim3 s;
  s.scale = 1.0 / scale;
  s.R = R.transpose();
  s.t = -(s.R * t) / scale;
  return s;
}

Eigen::Matrix4d Sim3::toMatrix() const {
  Eigen::Matrix4d M = Eigen::Matrix4d::Identity();
  M.topLeftCorner<3, 3>() = scale * R;
  M.topRightCorner<3, 1>() = t;
  return M;
}

Eigen::Isometry3d Sim3::applyToPose(const Eigen::Isometry3d& T_B_C) const {
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = R * T_B_C.linear();
  T.translation() = apply(T_B_C.translation());
  return T;
}

}  // namespace carve::geometry
