#pragma once

#include <opencv2/core.hpp>

#include "carve_ros/core/common/point_cloud.h"
#include "carve_ros/core/geometry/pinhole_camera.h"

namespace carve::mapping {

// Unprojects a depth image (CV_32FC1 metres, NaN/0/inf invalid, or CV_16UC1 millimetres, 0 and
// 65535 invalid) into the camera frame; `rgb` (CV_8UC3, same size) adds colours when not empty.
// Every `stride_px`-th pixel in each direction is used (geometry::forEachValidPixel with
// geometry::PixelRays). Throws carve::Error on a bad image.
PointCloud depthToPointCloud(const cv::Mat& depth, const geometry::PinholeCamera& camera,
                             const cv::Mat& rgb = cv::Mat(), int stride_px = 1);

}  // namespace carve::mapping
