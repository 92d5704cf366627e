#pragma once

#include <memory>
#include <string>

#include <nav_msgs/Path.h>
#include <ros/ros.h>
#include <tf2_ros/buffer.h>
#include <tf2_ros/transform_broadcaster.h>

#include "carve_ros/core/stream/map_alignment.h"
#include "carve_ros/core/stream/pipeline.h"
#include "carve_ros/ros/carve_params.h"
#include "carve_ros/ros/imu_input.h"

namespace carve_ros {

// Turns the pipeline's window results into messages: depth, confidence, CameraInfo, organised
// cloud, pose, path, the Window summary and TF (map -> camera, or map -> odom through the
// robot's tree). Poses are re-expressed in the map frame that ~map_alignment asks for (fixed by
// the first window of each chain). Every message is stamped with its source image's stamp; a
// transform is never sent twice with the same stamp. A window that defines the map frame anew
// (the first of a run, after a reset) is announced on `window` before its frames go out, so a
// map consumer clears before the new chain's clouds arrive. Runs on the worker thread.
class WindowPublisher {
 public:
  // `log_name`: the nodelet's name, for its log lines.
  WindowPublisher(ros::NodeHandle& nh, const CarveNodeletConfig& config, std::string log_name);

  // Needed for map -> odom (the robot's odom -> camera at each stamp).
  void setTfBuffer(std::shared_ptr<tf2_ros::Buffer> buffer) { tf_buffer_ = std::move(buffer); }
  // ~use_imu: the map's up from the accelerometer (borrowed; must outlive the publisher).
  void setImu(ImuInput* imu) { imu_ = imu; }
  // Returns the wall time spent converting and publishing, in ms.
  double publish(const carve::stream::WindowResult& window,
                 const carve::stream::ScaleEstimate& scale);
  // Clears the path (and publishes it empty), the map anchor and the TF stamp memory.
  void reset();

 private:
  // Fixes the map frame on a chain's first window; returns where its up came from.
  std::string anchorMap(const carve::stream::WindowResult& window, const std::string& camera_frame);
  std::optional<Eigen::Vector3d> imuUp(const carve::stream::WindowResult& window,
                                       const std::string& camera_frame);
  void publishTransform(const Eigen::Isometry3d& T_map_camera, const ros::Time& stamp,
                        const std::string& camera_frame);
  std::string cameraFrame(const carve::stream::FrameOutput& frame) const;

  const CarveNodeletConfig config_;
  const std::string log_name_;
  ros::Publisher depth_pub_, confidence_pub_, info_pub_, points_pub_, pose_pub_, path_pub_,
      window_pub_;
  tf2_ros::TransformBroadcaster tf_broadcaster_;
  std::shared_ptr<tf2_ros::Buffer> tf_buffer_;
  ImuInput* imu_ = nullptr;
  carve::stream::MapAnchor anchor_;
  nav_msgs::Path path_;
  ros::Time last_tf_stamp_;
};

}  // namespace carve_ros
