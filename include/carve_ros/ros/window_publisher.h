#pragma once

#include <cstddef>
#include <cstdint>
#include <memory>
#include <string>
#include <utility>
#include <vector>

#include <nav_msgs/Path.h>
#include <ros/ros.h>
#include <tf2_ros/buffer.h>
#include <tf2_ros/transform_broadcaster.h>

#include "carve_ros/MapCorrection.h"
#include "carve_ros/core/loop/map_builder.h"
#include "carve_ros/core/stream/pipeline.h"
#include "carve_ros/ros/carve_params.h"
#include "carve_ros/ros/imu_input.h"

namespace carve_ros {

// Turns the pipeline's window results into messages: depth, confidence, CameraInfo, organised
// cloud, pose, path, the Window summary and TF (map -> camera, or map -> odom through the
// robot's tree). Poses come from the core's MapBuilder (the map frame that ~map_alignment asks
// for, fixed by the first window of each chain, with the loop and re-levelling corrections so
// far); this class only gives it the robot's odometry and the accelerometer's up. Every message is
// stamped with its source image's stamp; a transform is never sent twice with the same stamp. A
// window that defines the map frame anew (the first of a run, after a reset) is announced on
// `window` before its frames go out, so a map consumer clears before the new chain's clouds arrive.
// Runs on the worker thread.
//
// Global corrections (CarveNodelet ~loop_closure, ~relevel): a closed loop or a re-levelling
// corrects the past through publishCorrection (MapCorrection on map_correction with every
// keyframe it moved, the latched path republished with those poses), and from then on every new
// pose, path entry and transform follows the MapBuilder's corrected map frame. What a TF consumer
// sees is what a SLAM system's map -> odom correction gives: map -> camera (or map -> odom) jumps
// once per correction, at the first keyframe published after it, and is continuous again until
// the next; transforms already sent are never re-sent (TF is not rewritten: a consumer that keeps
// the past, like the OctoMap, takes the corrected poses from map_correction). A loop
// correction's scale moves the camera positions only; depth and clouds keep the pipeline's scale.
class WindowPublisher {
 public:
  // `map`: the poses to publish (borrowed, same thread). `log_name`: the nodelet's name.
  WindowPublisher(ros::NodeHandle& nh, const CarveNodeletConfig& config,
                  carve::loop::MapBuilder& map, std::string log_name);

  // Needed for map -> odom (the robot's odom -> camera at each stamp).
  void setTfBuffer(std::shared_ptr<tf2_ros::Buffer> buffer) { tf_buffer_ = std::move(buffer); }
  // ~use_imu: the map's up from the accelerometer (borrowed; must outlive the publisher).
  void setImu(ImuInput* imu) { imu_ = imu; }
  // Returns the wall time spent converting and publishing, in ms.
  double publish(const carve::stream::WindowResult& window,
                 const carve::stream::ScaleEstimate& scale);
  // Clears the path (and publishes it empty) and the TF stamp memory (the caller resets the
  // MapBuilder).
  void reset();

  // A global correction: `correction` comes with its kind and statistics; this fills its header
  // (now, the map frame), its keyframe stamps and their corrected map <- camera optical poses,
  // publishes it and republishes the path with the corrected poses of the entries it holds.
  // Returns how many path poses were replaced.
  std::size_t publishCorrection(carve_ros::MapCorrection correction,
                                const std::vector<carve::loop::MapKeyframe>& keyframes);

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
      window_pub_, correction_pub_;
  tf2_ros::TransformBroadcaster tf_broadcaster_;
  std::shared_ptr<tf2_ros::Buffer> tf_buffer_;
  ImuInput* imu_ = nullptr;
  carve::loop::MapBuilder& map_;
  nav_msgs::Path path_;
  ros::Time last_tf_stamp_;
};

}  // namespace carve_ros
