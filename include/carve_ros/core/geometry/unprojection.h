#pragma once

#include <limits>
#include <optional>

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <opencv2/core.hpp>

#include "carve_ros/core/geometry/pinhole_camera.h"

namespace carve::geometry {

// A depth is valid when finite and > 0 (NaN, 0 and negatives mark holes).
inline bool validDepth(float d) { return d > 0.0f && d < std::numeric_limits<float>::infinity(); }

// The point at pixel (u, v) with depth z, in the camera frame.
Eigen::Vector3d unprojectPixel(const PinholeCamera& camera, double u, double v, double depth);

// Pixel of a camera-frame point; nullopt when behind the camera (z <= 0).
std::optional<Eigen::Vector2d> projectPoint(const PinholeCamera& camera,
                                            const Eigen::Vector3d& p_C);

// Depth map (CV_32FC1, camera.width x camera.height) to points (CV_32FC3) in the camera frame,
// or in frame W when T_W_C is given. Invalid depth gives NaN points. Throws carve::Error when
// the map is not CV_32FC1 or its size differs from the camera's.
cv::Mat unprojectDepth(const cv::Mat& depth, const PinholeCamera& camera);
cv::Mat unprojectDepth(const cv::Mat& depth, const PinholeCamera& camera,
                       const Eigen::Isometry3d& T_W_C);

// Renders world points (CV_32FC3, NaN = none) into a z-buffered depth map of the camera.
cv::Mat renderDepth(const cv::Mat& points_W, const PinholeCamera& camera,
                    const Eigen::Isometry3d& T_W_C);

}  // namespace carve::geometry
