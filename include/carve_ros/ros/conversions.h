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

#include "carve_ros/core/common/camera_intrinsics.h"
#include "carve_ros/core/common/image_layout.h"
#include "carve_ros/core/geometry/pinhole_camera.h"

// Free conversions between core types and ROS messages, testable without a master.
//
// The from-message conversions are the ROS boundary: each checks the message field by field
// (the ROS-free validators in core/common, shared with the bag reader) before touching its data,
// and throws only carve::Error, naming the field, what was expected and what came. No message,
// however its sizes lie or overflow, makes them read out of bounds or allocate more than its
// own data (plus the image limits of core/common/image_limits.h).
namespace carve_ros {

// rgb8, bgr8, rgba8, bgra8, mono8 or mono16 (scaled by 1/256) -> CV_8UC3 RGB (an owned copy).
// Row padding and data longer than step * height are fine; big-endian mono16 is swapped. See
// carve::checkImageLayout for what is rejected (zero, huge or elongated sizes, step < row,
// short data, other encodings).
cv::Mat toRgb(const sensor_msgs::Image& image);

// The image message's layout, checked field by field before its data is touched
// (carve::checkImageLayout, 64-bit sizes). cv_bridge is not used for input: it throws on padded
// data and trusts sizes that wrap in uint32. Throws carve::Error naming the field.
carve::ImageLayout checkImageMessage(const sensor_msgs::Image& image, carve::ImageUse use);

// A metric depth image (32FC1 metres, or 16UC1 / mono16 millimetres, REP 118; either byte
// order) -> CV_32FC1 metres, NaN invalid (32FC1 <= 0, NaN or inf; 16-bit 0). Same checks as toRgb.
cv::Mat toDepthMetres(const sensor_msgs::Image& image);

// CV_32FC1 -> 32FC1 image with the given header (NaN stays NaN: REP 118 invalid), built in place
// with one copy of the pixels (byte for byte cv_bridge::CvImage::toImageMsg's message). Throws
// carve::Error for another type.
sensor_msgs::ImagePtr toFloatImage(const cv::Mat& image, const std_msgs::Header& header);

// CV_8UC3 RGB -> rgb8 image with the given header. Throws carve::Error for another type.
sensor_msgs::ImagePtr toRgbImage(const cv::Mat& rgb, const std_msgs::Header& header);

// plumb_bob, D = 0, K/P from the camera, R = I (DESIGN.md §4). Same header as its depth image.
sensor_msgs::CameraInfoPtr toCameraInfo(const carve::geometry::PinholeCamera& camera,
                                        const std_msgs::Header& header);

// The CameraInfo's fields without ROS types, for the core's checks.
carve::CameraInfoFields cameraInfoFields(const sensor_msgs::CameraInfo& info);

// The intrinsics in a CameraInfo (K, or P for images rectified by image_proc); width/height from
// the message. Throws carve::Error naming the field unless usable (carve::checkCameraIntrinsics:
// sizes > 0, K/P/D finite, fx, fy > 0; an uncalibrated camera's K = 0 is rejected too).
carve::geometry::PinholeCamera fromCameraInfo(const sensor_msgs::CameraInfo& info,
                                              carve::CameraMatrix matrix = carve::CameraMatrix::kK);

// Organised XYZRGB cloud in the camera optical frame from depth + camera: x,y,z float32 at
// 0/4/8, rgb at 16 (PCL XYZRGB layout), confidence float32 at 20, point_step 32. Pixels with
// invalid depth are NaN points (is_dense = false). rgb may be empty (white) or any size (it is
// sampled at the depth pixel's position). confidence may be empty. The maths is
// geometry::PixelRays (one table per call); the data is written once, with no zero fill.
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
