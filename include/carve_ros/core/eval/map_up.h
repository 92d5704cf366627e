#pragma once

#include <vector>

#include <Eigen/Geometry>
#include <opencv2/core.hpp>

#include "carve_ros/core/geometry/pinhole_camera.h"

namespace carve::eval {

// How level a map is: the angle between its up axis (z) and the scene's true up.
//
// The true up of a sequence: the dominant horizontal surfaces (floors, table tops) of its
// ground-truth depth over every frame given, searched around the ground-truth cameras' own up
// (geometry::UpEstimator at full sampling). depth: CV_32FC1 in metres of `camera`'s size, one per
// pose; T_W_C: the ground-truth camera poses. Throws carve::Error when the lists differ in length
// or are empty.
Eigen::Vector3d trueUp(const std::vector<cv::Mat>& depth, const geometry::PinholeCamera& camera,
                       const std::vector<Eigen::Isometry3d>& T_W_C);

// The map frame's orientation in the ground truth's frame from matched camera orientations (a
// rotation average: exact up to the pose noise, unlike a trajectory alignment's rotation, which a
// short, nearly straight path leaves free about its direction). Throws carve::Error on lists of
// different or zero length.
Eigen::Matrix3d mapOrientation(const std::vector<Eigen::Isometry3d>& T_gt_C,
                               const std::vector<Eigen::Isometry3d>& T_map_C);

// Degrees between the map's z axis and up_gt (ground-truth frame), for the map orientation
// R_gt_map.
double mapUpErrorDeg(const Eigen::Matrix3d& R_gt_map, const Eigen::Vector3d& up_gt);

}  // namespace carve::eval
