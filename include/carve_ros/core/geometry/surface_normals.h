#pragma once

#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <opencv2/core.hpp>

#include "carve_ros/core/geometry/pinhole_camera.h"

namespace carve::geometry {

// Unit surface normals of a depth map (CV_32FC1, the camera's size) in frame W, from central
// differences on every `stride`-th pixel, facing the camera. Pixels whose neighbours are holes
// or lie on a depth edge (relative jump > max_relative_jump) give none.
std::vector<Eigen::Vector3d> surfaceNormals(const cv::Mat& depth, const PinholeCamera& camera,
                                            const Eigen::Isometry3d& T_W_C, int stride = 4,
                                            double max_relative_jump = 0.05);

}  // namespace carve::geometry
