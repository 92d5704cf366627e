#pragma once

#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>

namespace carve::geometry {

// The rotation closest to M in the Frobenius norm (SVD projection onto SO(3)).
Eigen::Matrix3d nearestRotation(const Eigen::Matrix3d& M);

// Angle of R in radians, in [0, pi].
double rotationAngle(const Eigen::Matrix3d& R);
// Geodesic distance angle(A^T B) in radians.
double rotationDistance(const Eigen::Matrix3d& A, const Eigen::Matrix3d& B);

// Exponential / logarithm maps between axis-angle vectors (rad) and rotations.
Eigen::Matrix3d rotationFromAxisAngle(const Eigen::Vector3d& axis_angle);
Eigen::Vector3d axisAngleFromRotation(const Eigen::Matrix3d& R);

// The network and TUM files store quaternions as (x, y, z, w); Eigen's constructor takes w
// first. These normalise and keep w >= 0.
Eigen::Quaterniond quaternionFromXYZW(const Eigen::Vector4d& xyzw);
Eigen::Vector4d quaternionToXYZW(const Eigen::Quaterniond& q);

// Weighted chordal L2 mean of rotations (projection of the weighted sum onto SO(3)).
// Throws carve::Error on empty input or mismatched sizes.
Eigen::Matrix3d averageRotations(const std::vector<Eigen::Matrix3d>& rotations,
                                 const std::vector<double>& weights);

// T_W_C from a camera-from-world [R|t] as the network reports it (rotation re-orthonormalised).
Eigen::Isometry3d poseFromCameraFromWorld(const Eigen::Matrix<double, 3, 4>& T_C_W);
Eigen::Matrix<double, 3, 4> cameraFromWorldFromPose(const Eigen::Isometry3d& T_W_C);

}  // namespace carve::geometry
