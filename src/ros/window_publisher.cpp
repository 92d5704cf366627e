#include "carve_ros/ros/window_publisher.h"

#include <geometry_msgs/PoseStamped.h>
#include <sensor_msgs/CameraInfo.h>
#include <sensor_msgs/Image.h>
#include <sensor_msgs/PointCloud2.h>
#include <boost/make_shared.hpp>

#include <algorithm>
#include <future>
#include <map>
#include <vector>

#include "carve_ros/Window.h"
#include "carve_ros/ros/conversions.h"
#include "carve_ros/ros/topics.h"

namespace carve_ros {

WindowPublisher::WindowPublisher(ros::NodeHandle& nh, const CarveNodeletConfig& config,
                                 carve::loop::MapBuilder& map, std::string log_name)
    : config_(config), log_name_(std::move(log_name)), map_(map) {
  // A window leaves as one burst of up to window_size messages per topic: a subscriber that
  // reads them a little later must find all of them queued, not the last 4.
  const std::uint32_t burst =
      static_cast<std::uint32_t>(std::max(4, config_.pipeline.windows.window_size));
  depth_pub_ = nh.advertise<sensor_msgs::Image>(topics::kDepth, burst);
  confidence_pub_ = nh.advertise<sensor_msgs::Image>(topics::kDepthConfidence, burst);
  info_pub_ = nh.advertise<sensor_msgs::CameraInfo>(topics::kDepthCameraInfo, burst);
  points_pub_ = nh.advertise<sensor_msgs::PointCloud2>(topics::kPoints, burst);
  pose_pub_ = nh.advertise<geometry_msgs::PoseStamped>(topics::kPose, std::max(16u, burst));
  path_pub_ = nh.advertise<nav_msgs::Path>(topics::kPath, 1, /*latch=*/true);
  window_pub_ = nh.advertise<carve_ros::Window>(topics::kWindow, 4);
  // Not latched: a stale correction must not reach a map of a later chain (a replayed bag
  // repeats its stamps).
  correction_pub_ = nh.advertise<carve_ros::MapCorrection>(topics::kMapCorrection, 4);
  path_.header.frame_id = config_.map_frame;
}

void WindowPublisher::reset() {
  path_.poses.clear();
  // The latched path goes empty at once: rviz and late subscribers see the reset.
  path_.header.stamp = ros::Time::now();
  path_pub_.publish(boost::make_shared<nav_msgs::Path>(path_));
  last_tf_stamp_ = ros::Time();
}

std::size_t WindowPublisher::publishCorrection(
    carve_ros::MapCorrection correction, const std::vector<carve::loop::MapKeyframe>& keyframes) {
  correction.header.stamp = ros::Time::now();
  correction.header.frame_id = config_.map_frame;
  correction.keyframe_stamps.clear();
  correction.poses.clear();
  std::map<std::int64_t, geometry_msgs::Pose> by_stamp;
  for (const carve::loop::MapKeyframe& keyframe : keyframes) {
    const std::int64_t stamp_ns = keyframe.stamp_ns;
    if (stamp_ns < 0 || by_stamp.count(stamp_ns)) continue;  // each stamp once
    ros::Time stamp;
    stamp.fromNSec(static_cast<std::uint64_t>(stamp_ns));
    const geometry_msgs::Pose pose = toPose(keyframe.T_map_C);
    by_stamp[stamp_ns] = pose;
    correction.keyframe_stamps.push_back(stamp);
    correction.poses.push_back(pose);
  }
  correction_pub_.publish(boost::make_shared<carve_ros::MapCorrection>(correction));
  std::size_t replaced = 0;
  for (auto& entry : path_.poses) {
    const auto it = by_stamp.find(static_cast<std::int64_t>(entry.header.stamp.toNSec()));
    if (it == by_stamp.end()) continue;
    entry.pose = it->second;
    ++replaced;
  }
  path_.header.stamp = correction.header.stamp;
  path_pub_.publish(boost::make_shared<nav_msgs::Path>(path_));
  return replaced;
}

std::string WindowPublisher::cameraFrame(const carve::stream::FrameOutput& frame) const {
  if (!config_.camera_frame.empty()) return config_.camera_frame;
  return frame.name.empty() ? "carve_camera_optical" : frame.name;
}

std::optional<Eigen::Vector3d> WindowPublisher::imuUp(const carve::stream::WindowResult& window,
                                                      const std::string& camera_frame) {
  if (!imu_) return std::nullopt;
  std::string why;
  std::optional<Eigen::Vector3d> up = imu_->upInFirstCamera(window, camera_frame, &why);
  if (!up) {
    ROS_WARN_NAMED(log_name_, "use_imu: %s; the map is levelled from the images instead",
                   why.c_str());
  }
  return up;
}

std::string WindowPublisher::anchorMap(const carve::stream::WindowResult& window,
                                       const std::string& camera_frame) {
  const carve::stream::MapAnchor& anchor = map_.mapAnchor();
  if (anchor.anchored() && !window.first_in_chain) return "";
  std::optional<Eigen::Isometry3d> T_odom_camera;
  if (anchor.mode() == carve::stream::MapAlignment::kOdom && tf_buffer_) {
    ros::Time stamp;
    stamp.fromNSec(static_cast<std::uint64_t>(window.frames.front().stamp_ns));
    try {
      T_odom_camera = fromTransform(tf_buffer_
                                        ->lookupTransform(config_.odom_frame, camera_frame, stamp,
                                                          ros::Duration(config_.tf_timeout_s))
                                        .transform);
    } catch (const tf2::TransformException& e) {
      ROS_WARN_NAMED(log_name_,
                     "map_alignment odom: no %s -> %s at the first frame (%s); the map is levelled "
                     "by gravity instead",
                     config_.odom_frame.c_str(), camera_frame.c_str(), e.what());
    }
  }
  // kOdom without odometry at the first frame falls back to gravity.
  const bool levelled = anchor.mode() == carve::stream::MapAlignment::kGravity ||
                        (anchor.mode() == carve::stream::MapAlignment::kOdom && !T_odom_camera);
  map_.anchor(window, T_odom_camera,
              levelled ? imuUp(window, camera_frame) : std::optional<Eigen::Vector3d>());
  if (!anchor.anchored()) return "";
  const std::string source =
      levelled ? anchor.upSource() : carve::stream::mapAlignmentName(anchor.mode());
  const Eigen::Vector3d up = anchor.T_map_chain().linear().transpose().col(2);
  ROS_INFO_NAMED(log_name_,
                 "map frame '%s' fixed (%s, up from %s): up in the pipeline's frame = (%.3f, "
                 "%.3f, %.3f), %d horizontal-surface normals agree",
                 config_.map_frame.c_str(), carve::stream::mapAlignmentName(anchor.mode()).c_str(),
                 source.c_str(), up.x(), up.y(), up.z(), anchor.supportingNormals());
  return source;
}

void WindowPublisher::publishTransform(const Eigen::Isometry3d& T_map_camera,
                                       const ros::Time& stamp, const std::string& camera_frame) {
  if (!config_.publish_tf || stamp <= last_tf_stamp_) return;  // never the same stamp twice
  std_msgs::Header header;
  header.stamp = stamp;
  header.frame_id = config_.map_frame;
  if (config_.odom_frame.empty()) {
    tf_broadcaster_.sendTransform(toTransform(T_map_camera, header, camera_frame));
  } else {
    // REP 105: odom keeps its parent-less chain to the camera; we publish map -> odom so that
    // map -> camera equals the estimate. T_map_odom = T_map_camera * T_odom_camera^-1. publish()
    // waited (bounded) for the window's newest stamp, so this lookup does not wait.
    if (!tf_buffer_) return;
    try {
      const auto T_odom_camera = fromTransform(
          tf_buffer_->lookupTransform(config_.odom_frame, camera_frame, stamp).transform);
      tf_broadcaster_.sendTransform(
          toTransform(T_map_camera * T_odom_camera.inverse(), header, config_.odom_frame));
    } catch (const tf2::TransformException& e) {
      ROS_WARN_THROTTLE_NAMED(5.0, log_name_, "map -> %s not published: %s",
                              config_.odom_frame.c_str(), e.what());
      return;
    }
  }
  last_tf_stamp_ = stamp;
}

double WindowPublisher::publish(const carve::stream::WindowResult& window,
                                const carve::stream::ScaleEstimate& scale) {
  const ros::WallTime start = ros::WallTime::now();
  auto summary = boost::make_shared<carve_ros::Window>();
  summary->header.frame_id = config_.map_frame;
  summary->window_id = window.window_id;
  summary->engine = window.engine_name;
  summary->scale = scale.scale;
  summary->scale_mode = carve::stream::scaleModeName(scale.mode);
  summary->alignment_residual = window.alignment.residual;
  summary->alignment_inliers = window.alignment.inliers;
  summary->segment = static_cast<std::uint32_t>(std::max(0, window.segment));
  summary->new_segment = window.new_segment;
  summary->map_reset = window.first_in_chain;
  summary->segment_reason = window.segment_reason;
  summary->rejected = window.rejected;
  summary->reject_reason = window.reason;
  summary->inference_ms = window.inference_ms;
  summary->alignment_ms = window.alignment_ms;
  summary->output_ms = window.output_ms;

  if (!window.frames.empty()) {
    summary->map_up_source = anchorMap(window, cameraFrame(window.frames.front()));
    summary->intrinsics_calibrated = window.frames.front().calibrated;
  }
  std::vector<Eigen::Isometry3d> T_map_C;
  T_map_C.reserve(window.frames.size());
  std::vector<geometry_msgs::PoseStamped> poses;
  poses.reserve(window.frames.size());
  for (const auto& frame : window.frames) {
    geometry_msgs::PoseStamped pose;
    pose.header.stamp.fromNSec(static_cast<std::uint64_t>(frame.stamp_ns));
    pose.header.frame_id = config_.map_frame;
    T_map_C.push_back(map_.mapPose(frame));
    pose.pose = toPose(T_map_C.back());
    summary->frame_stamps.push_back(pose.header.stamp);
    summary->poses.push_back(pose.pose);
    summary->fx.push_back(frame.camera.fx);
    summary->fy.push_back(frame.camera.fy);
    summary->cx.push_back(frame.camera.cx);
    summary->cy.push_back(frame.camera.cy);
    summary->focal_error.push_back(frame.focal_error);
    summary->fov_x_estimated_deg.push_back(frame.camera_estimated.fovX() * 180.0 / M_PI);
    summary->width = frame.camera.width;
    summary->height = frame.camera.height;
    summary->header.stamp = pose.header.stamp;
    poses.push_back(pose);
  }
  if (summary->header.stamp.isZero()) summary->header.stamp = ros::Time::now();
  // A new map frame is announced before its clouds (the map consumer clears first).
  if (window.first_in_chain) window_pub_.publish(summary);

  if (!config_.odom_frame.empty() && config_.publish_tf && tf_buffer_ && !poses.empty()) {
    // One bounded wait for the newest stamp: then every older one is there too.
    std::string why;
    tf_buffer_->canTransform(config_.odom_frame, cameraFrame(window.frames.back()),
                             poses.back().header.stamp, ros::Duration(config_.tf_timeout_s), &why);
  }
  // Every frame's light outputs first (pose, TF, depth, CameraInfo), then the clouds, the one
  // costly part (~6 MB each at 640x480): a TF or depth consumer does not wait for them.
  std::vector<std_msgs::Header> headers(window.frames.size());
  for (std::size_t i = 0; i < window.frames.size(); ++i) {
    const carve::stream::FrameOutput& frame = window.frames[i];
    std_msgs::Header& header = headers[i];
    header.stamp = poses[i].header.stamp;
    header.frame_id = cameraFrame(frame);
    publishTransform(T_map_C[i], header.stamp, header.frame_id);
    pose_pub_.publish(boost::make_shared<geometry_msgs::PoseStamped>(poses[i]));
    path_.poses.push_back(poses[i]);
    if (depth_pub_.getNumSubscribers() > 0) depth_pub_.publish(toFloatImage(frame.depth, header));
    if (confidence_pub_.getNumSubscribers() > 0 && !frame.confidence.empty())
      confidence_pub_.publish(toFloatImage(frame.confidence, header));
    if (info_pub_.getNumSubscribers() > 0) info_pub_.publish(toCameraInfo(frame.camera, header));
  }
  if (!window.frames.empty()) {
    const std::size_t max_length = static_cast<std::size_t>(std::max(1, config_.max_path_length));
    if (path_.poses.size() > max_length) {
      path_.poses.erase(path_.poses.begin(), path_.poses.end() - max_length);
    }
    path_.header.stamp = summary->header.stamp;
    path_pub_.publish(boost::make_shared<nav_msgs::Path>(path_));
  }
  if (points_pub_.getNumSubscribers() > 0 && !window.frames.empty()) {
    // Two stages in step: the next cloud is built on a helper thread while roscpp serialises
    // this one for the subscribers in other processes (each about half of a cloud's cost).
    auto build = [&window, &headers](std::size_t i) {
      const carve::stream::FrameOutput& frame = window.frames[i];
      return toOrganisedCloud(frame.depth, frame.rgb, frame.confidence, frame.camera, headers[i]);
    };
    std::future<sensor_msgs::PointCloud2Ptr> next = std::async(std::launch::async, build, 0);
    for (std::size_t i = 0; i < window.frames.size(); ++i) {
      const sensor_msgs::PointCloud2Ptr cloud = next.get();
      if (i + 1 < window.frames.size()) next = std::async(std::launch::async, build, i + 1);
      points_pub_.publish(cloud);
    }
  }
  if (!window.first_in_chain) window_pub_.publish(summary);
  return (ros::WallTime::now() - start).toSec() * 1e3;
}

}  // namespace carve_ros
