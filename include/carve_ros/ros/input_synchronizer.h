#pragma once

#include <cstdint>
#include <functional>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <string>

#include <image_transport/image_transport.h>
#include <message_filters/pass_through.h>
#include <message_filters/sync_policies/approximate_time.h>
#include <message_filters/synchronizer.h>
#include <ros/ros.h>
#include <sensor_msgs/CameraInfo.h>
#include <sensor_msgs/CompressedImage.h>
#include <sensor_msgs/Image.h>
#include <tf2_ros/buffer.h>

#include "carve_ros/core/common/camera_intrinsics.h"
#include "carve_ros/core/common/frame.h"
#include "carve_ros/ros/carve_params.h"
#include "carve_ros/ros/health_monitor.h"
#include "carve_ros/ros/tf_waiter.h"

namespace carve_ros {

// What a frame must carry before the pipeline may see it, derived once from the configuration.
struct InputNeeds {
  bool depth = false;        // metric depth paired by approximate time (scale_mode metric_depth,
                             // groundtruth engine)
  bool camera_info = false;  // CameraInfo paired by approximate time (groundtruth engine,
                             // intrinsics calibrated)
  bool pose = false;         // a TF pose at the image stamp (groundtruth, external_trajectory)
  std::string pose_target;   // TF frames of that pose; an empty source = the image's frame_id
  std::string pose_source;

  static InputNeeds from(const CarveNodeletConfig& config);
};

// Turns CarveNodelet's input topics into complete frames, without ever blocking a callback or
// sleep-polling. Colour comes raw or compressed (decoded here), metric depth raw or
// compressedDepth; each message is validated first (a bad one is dropped and counted in the
// HealthMonitor with its topic and reason) and only valid ones enter the pairing. The image is
// paired by approximate time (message_filters) with metric depth (~depth_sync_tolerance_s) and,
// when the calibration is required, with its CameraInfo (~camera_info_sync_tolerance_s);
// otherwise the latest valid CameraInfo is attached. CameraInfo gives K, or P for images
// rectified by image_proc (~rectified). When a pose is needed the frame waits for TF through
// tf2's transformable-request callback (what tf2_ros's MessageFilter does), bounded by
// ~tf_timeout_s (TfWaiter).
// Frames are handed to `on_frame` from the thread that completed them (a subscriber callback
// or the TF listener); it must be quick (the keyframe gate).
class InputSynchronizer {
 public:
  using FrameCallback = std::function<void(carve::Frame&& frame, const std_msgs::Header& header)>;

  InputSynchronizer(ros::NodeHandle& nh, const CarveNodeletConfig& config,
                    std::shared_ptr<tf2_ros::Buffer> tf_buffer, HealthMonitor& health,
                    FrameCallback on_frame, std::string log_name);
  ~InputSynchronizer();
  InputSynchronizer(const InputSynchronizer&) = delete;
  InputSynchronizer& operator=(const InputSynchronizer&) = delete;

  // Unsubscribes and cancels waiting TF requests; no callback runs after it returns.
  void shutdown();
  std::string imageTopic() const;

 private:
  // Entry points: each validates its message and hands it on (to the pairing or onSet).
  void colourIn(const sensor_msgs::ImageConstPtr& image);
  void compressedColourIn(const sensor_msgs::CompressedImageConstPtr& image);
  void depthIn(const sensor_msgs::ImageConstPtr& depth);
  void compressedDepthIn(const sensor_msgs::CompressedImageConstPtr& depth);
  void cameraInfoIn(const sensor_msgs::CameraInfoConstPtr& info);
  // A complete set (depth and info null when not paired).
  void onSet(const sensor_msgs::ImageConstPtr& image, const sensor_msgs::ImageConstPtr& depth,
             const sensor_msgs::CameraInfoConstPtr& info);
  void onImageDepth(const sensor_msgs::ImageConstPtr& image,
                    const sensor_msgs::ImageConstPtr& depth);
  void onImageInfo(const sensor_msgs::ImageConstPtr& image,
                   const sensor_msgs::CameraInfoConstPtr& info);
  // Converts and validates; false (counted) when the set must be dropped.
  bool assemble(const sensor_msgs::Image& image, const sensor_msgs::Image* depth,
                const sensor_msgs::CameraInfo* info, carve::Frame* frame);
  // Counts a valid colour image and hands it to the pairing.
  void admitImage(const sensor_msgs::ImageConstPtr& image);
  // Warns (log + diagnostics) once per change of a CameraInfo's unhandled distortion.
  void warnAboutDistortion(const sensor_msgs::CameraInfo& info);
  void completeWithPose(carve::Frame&& frame, const std_msgs::Header& header);
  void deliver(carve::Frame&& frame, const std_msgs::Header& header);
  // Counts the dropped message by topic and logs the reason (throttled).
  void drop(const std::string& topic, const std::string& reason);
  void tfMissing(const std::string& what);

  const CarveNodeletConfig config_;
  const InputNeeds needs_;
  std::shared_ptr<tf2_ros::Buffer> tf_buffer_;
  HealthMonitor& health_;
  FrameCallback on_frame_;
  const std::string log_name_;
  const carve::CameraMatrix camera_matrix_;  // K, or P for images rectified by image_proc
  const double pairing_tolerance_s_;         // the widest tolerance of the pairing in use

  using ImageDepthPolicy =
      message_filters::sync_policies::ApproximateTime<sensor_msgs::Image, sensor_msgs::Image>;
  using ImageInfoPolicy =
      message_filters::sync_policies::ApproximateTime<sensor_msgs::Image, sensor_msgs::CameraInfo>;
  using ImageDepthInfoPolicy =
      message_filters::sync_policies::ApproximateTime<sensor_msgs::Image, sensor_msgs::Image,
                                                      sensor_msgs::CameraInfo>;
  std::unique_ptr<image_transport::ImageTransport> image_transport_;
  image_transport::Subscriber image_sub_;  // transport raw
  ros::Subscriber compressed_sub_, depth_sub_, info_sub_;
  // Only messages whose layout checks out reach the pairing: a bad one is counted once, by its
  // own topic, and never pairs with anything.
  message_filters::PassThrough<sensor_msgs::Image> valid_images_, valid_depths_;
  message_filters::PassThrough<sensor_msgs::CameraInfo> valid_infos_;
  std::unique_ptr<message_filters::Synchronizer<ImageDepthPolicy>> image_depth_sync_;
  std::unique_ptr<message_filters::Synchronizer<ImageInfoPolicy>> image_info_sync_;
  std::unique_ptr<message_filters::Synchronizer<ImageDepthInfoPolicy>> image_depth_info_sync_;
  std::string image_topic_, depth_topic_, info_topic_, partners_;

  std::mutex mutex_;  // everything below; never held while calling out
  bool shut_down_ = false;
  std::optional<carve::geometry::PinholeCamera> camera_;  // the latest valid CameraInfo's
  std::string distortion_warned_;                         // the distortion last warned about
  std::int64_t next_index_ = 0;
  std::uint64_t images_in_ = 0, paired_ = 0;
  std::unique_ptr<TfWaiter> tf_waiter_;  // frames waiting for their pose (~tf_timeout_s)
};

}  // namespace carve_ros
