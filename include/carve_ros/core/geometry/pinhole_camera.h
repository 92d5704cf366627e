#pragma once

#include <Eigen/Core>

namespace carve::geometry {

// A distortion-free pinhole camera in pixels (OpenCV / ROS optical axes: x right, y down,
// z forward). Pixel centres sit at integer coordinates, as in OpenCV and the reference.
struct PinholeCamera {
  double fx = 0.0;
  double fy = 0.0;
  double cx = 0.0;
  double cy = 0.0;
  int width = 0;
  int height = 0;

  bool valid() const { return fx > 0.0 && fy > 0.0 && width > 0 && height > 0; }

  Eigen::Matrix3d K() const {
    Eigen::Matrix3d k = Eigen::Matrix3d::Identity();
    k(0, 0) = fx;
    k(1, 1) = fy;
    k(0, 2) = cx;
    k(1, 2) = cy;
    return k;
  }

  // The same camera seen through an image resized by (sx, sy): pixel u maps to u*sx.
  PinholeCamera scaled(double sx, double sy, int new_width, int new_height) const {
    return PinholeCamera{fx * sx, fy * sy, cx * sx, cy * sy, new_width, new_height};
  }

  // Ray through pixel (u, v) with z = 1, in the camera frame.
  Eigen::Vector3d ray(double u, double v) const {
    return Eigen::Vector3d((u - cx) / fx, (v - cy) / fy, 1.0);
  }

  // Vertical and horizontal field of view in radians.
  double fovY() const;
  double fovX() const;
};

}  // namespace carve::geometry
