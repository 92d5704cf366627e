#pragma once

#include <string>

#include <geometry_msgs/Pose.h>
#include <geometry_msgs/TransformStamped.h>
#include <sensor_msgs/CameraInfo.h>
#include <sensor_msgs/Image.h>
#include <sensor_msgs/PointCloud2.h>
#include <std_msgs/Header.h>
#include <Eigen/Geometry>
#include <opencv2/core.hpp>

#include "carve_ros/core/geometry/pinhole_camera.h"

// Free conversions between core types and ROS messages, testable without a master.
namespace carve_ros {

// Any image cv_bridge can turn into RGB (rgb8, bgr8, rgba8, bgra8, mono8, mono16) -> CV_8UC3 RGB.
// Throws carve::Error naming the encoding (and the valid ones) or the bad size.
cv::Mat toRgb(const sensor_msgs::Image& image);

// A metric depth image (32FC1 metres or 16UC1 millimetres, REP 118) -> CV_32FC1 metres, NaN
// invalid.
cv::Mat toDepthMetres(const sensor_msgs::Image& image);

// CV_32FC1 -> 32FC1 image with the given header (NaN stays NaN: REP 118 invalid).
sensor_msgs::ImagePtr toFloatImage(const cv::Mat& image, const std_msgs::Header& header);

// plumb_bob, D = 0, K/P from the camera, R = I (DESIGN.md §4). Same header as its depth image.
sensor_msgs::CameraInfoPtr toCameraInfo(const carve::geometry::PinholeCamera& camera,
                                        const std_msgs::Header& header);

// The intrinsics in a CameraInfo (K); width/height from the message.
carve::geometry::PinholeCamera fromCameraInfo(const sensor_msgs::CameraInfo& info);

// Organised XYZRGB cloud in the camera optical frame from depth + camera: x,y,z float32 at
// 0/4/8, rgb at 16 (PCL XYZRGB layout), confidence float32 at 20, point_step 32. Pixels with
// invalid depth are NaN points (is_dense = false). rgb may be empty (white) or any size (it is
// sampled at the depth pixel's position). confidence may be empty.
sensor_msgs::PointCloud2Ptr toOrganisedCloud(const cv::Mat& depth_m, const cv::Mat& rgb,
                                             const cv::Mat& confidence,
                                             const carve::geometry::PinholeCamera& camera,
                                             const std_msgs::Header& header);

geometry_msgs::Pose toPose(const Eigen::Isometry3d& T);
Eigen::Isometry3d fromPose(const geometry_msgs::Pose& pose);
geometry_msgs::TransformStamped toTransform(const Eigen::Isometry3d& T_parent_child,
                                            const std_msgs::Header& header,
                                            const std::string& child_frame);
Eigen::Isometry3d fromTransform(const geometry_msgs::Transform& transform);

}  // namespace carve_ros
