#pragma once

#include <cmath>
#include <initializer_list>

#include <Eigen/Geometry>

#include "carve_ros/core/common/point_cloud.h"
#include "carve_ros/core/common/trajectory.h"

namespace carve::eval::test {

// A camera at (x, y, z) turned yaw_deg about z, at time t.
inline StampedPose pose(double t, double x, double y, double z, double yaw_deg = 0.0) {
  StampedPose p;
  p.stamp_s = t;
  p.T_W_C.linear() =
      Eigen::AngleAxisd(yaw_deg * M_PI / 180.0, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  p.T_W_C.translation() = Eigen::Vector3d(x, y, z);
  return p;
}

inline PointCloud cloudOf(std::initializer_list<Eigen::Vector3f> points) {
  PointCloud c;
  c.points = points;
  return c;
}

}  // namespace carve::eval::test
