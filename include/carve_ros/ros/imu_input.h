#pragma once

#include <cstdint>
#include <memory>
#include <mutex>
#include <optional>
#include <string>

#include <ros/ros.h>
#include <sensor_msgs/Imu.h>
#include <tf2_ros/buffer.h>
#include <Eigen/Core>

#include "carve_ros/core/geometry/accelerometer_gravity.h"
#include "carve_ros/core/stream/pipeline.h"
#include "carve_ros/ros/health_monitor.h"

namespace carve_ros {

// Where down is, from an accelerometer (sensor_msgs/Imu on `imu`), for ~map_alignment gravity.
// Samples are kept in the IMU's own frame. Asked for up at a chain's first window, each sample
// is rotated into the first camera's frame by the window's own camera rotation at its stamp and
// the IMU->camera rotation from TF (the IMU is taken to be rigidly mounted on the camera, as in
// RealSense / Azure Kinect / OAK drivers, so the newest transform is used), then averaged. A
// message without a usable acceleration is dropped and counted on its topic.
class ImuInput {
 public:
  ImuInput(ros::NodeHandle& nh, std::shared_ptr<tf2_ros::Buffer> tf_buffer, HealthMonitor& health,
           std::string log_name);
  void shutdown();

  // Up (unit vector, opposite to gravity) in the optical frame of the window's first output
  // frame, from the samples stamped over the window; nullopt with *why when there are too few,
  // the camera accelerated, or TF from the IMU's frame to camera_frame is missing.
  std::optional<Eigen::Vector3d> upInFirstCamera(const carve::stream::WindowResult& window,
                                                 const std::string& camera_frame, std::string* why);
  std::string topic() const { return topic_; }

 private:
  void callback(const sensor_msgs::ImuConstPtr& imu);

  std::shared_ptr<tf2_ros::Buffer> tf_buffer_;
  HealthMonitor& health_;
  const std::string log_name_;
  ros::Subscriber sub_;
  std::string topic_;

  std::mutex mutex_;  // everything below
  carve::geometry::AccelerometerGravity gravity_;
  std::string imu_frame_;
};

}  // namespace carve_ros
