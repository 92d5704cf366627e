#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>

namespace carve::geometry {

// A similarity transform x -> scale * R * x + t. As with rigid transforms, S_A_B maps points
// of frame B into frame A; a window's frame L is tied to the global frame W by S_W_L.
struct Sim3 {
  double scale = 1.0;
  Eigen::Matrix3d R = Eigen::Matrix3d::Identity();
  Eigen::Vector3d t = Eigen::Vector3d::Zero();

  static Sim3 identity() { return Sim3{}; }
  static Sim3 fromIsometry(const Eigen::Isometry3d& T, double scale = 1.0);
  // Throws carve::Error when the 4x4 matrix is not a similarity (non-orthogonal block, bad
  // last row, non-positive scale).
  static Sim3 fromMatrix(const Eigen::Matrix4d& M);

  Eigen::Vector3d apply(const Eigen::Vector3d& p) const { return scale * (R * p) + t; }
  Eigen::Vector3d operator*(const Eigen::Vector3d& p) const { return apply(p); }

  // (this * other)(x) = this(other(x)).
  Sim3 compose(const Sim3& other) const;
  Sim3 operator*(const Sim3& other) const { return compose(other); }
  Sim3 inverse() const;
  Eigen::Matrix4d toMatrix() const;

  // A rigid camera pose T_B_C carried into frame A: the rotation composes, the position is
  // mapped as a point (scale changes where the camera is, not how it is oriented).
  Eigen::Isometry3d applyToPose(const Eigen::Isometry3d& T_B_C) const;
};

}  // namespace carve::geometry
