#include "carve_ros/ros/imu_input.h"

#include <algorithm>
#include <cmath>
#include <vector>

#include "carve_ros/ros/conversions.h"

namespace carve_ros {

ImuInput::ImuInput(ros::NodeHandle& nh, std::shared_ptr<tf2_ros::Buffer> tf_buffer,
                   HealthMonitor& health, std::string log_name)
    : tf_buffer_(std::move(tf_buffer)), health_(health), log_name_(std::move(log_name)) {
  // 200-400 Hz drivers: a deep queue, the callback is a few additions.
  sub_ = nh.subscribe("imu", 400, &ImuInput::callback, this);
  topic_ = sub_.getTopic();
}

void ImuInput::shutdown() { sub_.shutdown(); }

void ImuInput::callback(const sensor_msgs::ImuConstPtr& imu) try {
  const auto& a = imu->linear_acceleration;
  std::string problem;
  if (imu->linear_acceleration_covariance[0] == -1.0) {
    problem = "linear_acceleration_covariance[0] is -1: the message has no acceleration";
  } else if (!std::isfinite(a.x) || !std::isfinite(a.y) || !std::isfinite(a.z)) {
    problem = "linear_acceleration is not finite";
  } else if (imu->header.frame_id.empty()) {
    problem = "header.frame_id is empty: the IMU's frame is needed to rotate it into the camera";
  }
  if (!problem.empty()) {
    health_.noteBadInput(topic_, problem);
    ROS_WARN_THROTTLE_NAMED(5.0, log_name_, "dropping a message on %s: %s", topic_.c_str(),
                            problem.c_str());
    return;
  }
  std::lock_guard<std::mutex> lock(mutex_);
  imu_frame_ = imu->header.frame_id;
  gravity_.addSample(static_cast<std::int64_t>(imu->header.stamp.toNSec()),
                     Eigen::Vector3d(a.x, a.y, a.z));
} catch (const std::exception& e) {
  // A roscpp callback: nothing may escape.
  health_.noteError(std::string("imu callback: ") + e.what());
}

std::optional<Eigen::Vector3d> ImuInput::upInFirstCamera(const carve::stream::WindowResult& window,
                                                         const std::string& camera_frame,
                                                         std::string* why) {
  std::string imu_frame;
  {
    std::lock_guard<std::mutex> lock(mutex_);
    imu_frame = imu_frame_;
  }
  if (imu_frame.empty()) {
    *why = "no message on " + topic_;
    return std::nullopt;
  }
  Eigen::Quaterniond R_C_I = Eigen::Quaterniond::Identity();
  if (imu_frame != camera_frame) {
    if (!tf_buffer_) {
      *why = "no TF buffer";
      return std::nullopt;
    }
    try {
      R_C_I = Eigen::Quaterniond(
          fromTransform(
              tf_buffer_->lookupTransform(camera_frame, imu_frame, ros::Time(0)).transform)
              .linear());
    } catch (const tf2::TransformException& e) {
      *why = "no TF " + camera_frame + " <- " + imu_frame + ": " + e.what();
      return std::nullopt;
    }
  }
  // The IMU's orientation in the first camera's frame at each frame of the window.
  std::vector<carve::geometry::StampedRotation> R_F_I;
  const carve::stream::FrameOutput& first = window.frames.front();
  for (const auto& frame : window.frames) {
    const Eigen::Quaterniond R_F_C(first.T_W_C.linear().transpose() * frame.T_W_C.linear());
    R_F_I.push_back({frame.stamp_ns, (R_F_C * R_C_I).normalized()});
  }
  std::sort(R_F_I.begin(), R_F_I.end(),
            [](const auto& a, const auto& b) { return a.stamp_ns < b.stamp_ns; });
  if (R_F_I.size() < 2 || R_F_I.front().stamp_ns == R_F_I.back().stamp_ns) {
    // One frame: the samples of the half second around it.
    R_F_I = {{R_F_I.front().stamp_ns - 250'000'000, R_F_I.front().R_F_C},
             {R_F_I.front().stamp_ns + 250'000'000, R_F_I.front().R_F_C}};
  }
  carve::geometry::GravityEstimate estimate;
  {
    std::lock_guard<std::mutex> lock(mutex_);
    estimate = gravity_.estimateInFrame(R_F_I);
  }
  if (!estimate.up) {
    *why = "the accelerometer on " + topic_ + " over the first window: " + estimate.problem;
    return std::nullopt;
  }
  return estimate.up;
}

}  // namespace carve_ros
