// CarveNodelet: camera frames in; depth, CameraInfo, PointCloud2, pose, path, window and TF out.
// The nodelet only converts and schedules; carve::stream::Pipeline does the work on a worker
// thread behind a small drop-oldest queue, so the image callback never blocks.

#include <atomic>
#include <chrono>
#include <condition_variable>
#include <deque>
#include <memory>
#include <mutex>
#include <string>
#include <thread>

#include <diagnostic_updater/diagnostic_updater.h>
#include <image_transport/image_transport.h>
#include <nodelet/nodelet.h>
#include <ros/ros.h>
#include <sensor_msgs/CameraInfo.h>
#include <sensor_msgs/Image.h>
#include <std_srvs/Trigger.h>
#include <tf2_ros/buffer.h>
#include <tf2_ros/transform_listener.h>
#include <pluginlib/class_list_macros.hpp>

#include "carve_ros/core/common/error.h"
#include "carve_ros/core/stream/engine_factory.h"
#include "carve_ros/core/stream/pipeline.h"
#include "carve_ros/ros/carve_params.h"
#include "carve_ros/ros/conversions.h"
#include "carve_ros/ros/health_monitor.h"
#include "carve_ros/ros/topics.h"
#include "carve_ros/ros/window_publisher.h"

namespace carve_ros {

class CarveNodelet : public nodelet::Nodelet {
 public:
  ~CarveNodelet() override;

 private:
  void onInit() override;
  void imageCallback(const sensor_msgs::ImageConstPtr& image);
  void cameraInfoCallback(const sensor_msgs::CameraInfoConstPtr& info);
  void depthCallback(const sensor_msgs::ImageConstPtr& depth);
  bool fillGroundTruth(const std_msgs::Header& header, carve::Frame& frame);
  void workerLoop();
  void publishResults(const std::vector<carve::stream::WindowResult>& results,
                      const std::string& camera_frame);
  bool resetService(std_srvs::Trigger::Request&, std_srvs::Trigger::Response& response);
  bool pauseService(std_srvs::Trigger::Request&, std_srvs::Trigger::Response& response);
  bool resumeService(std_srvs::Trigger::Request&, std_srvs::Trigger::Response& response);

  CarveNodeletConfig config_;
  std::unique_ptr<carve::stream::WindowEngine> engine_;
  std::unique_ptr<carve::stream::Pipeline> pipeline_;
  std::unique_ptr<WindowPublisher> publisher_;
  std::unique_ptr<HealthMonitor> health_;
  std::unique_ptr<diagnostic_updater::Updater> diagnostics_;
  ros::WallTimer diagnostics_timer_;  // wall time: a paused bag clock must not stop it

  std::unique_ptr<image_transport::ImageTransport> image_transport_;
  image_transport::Subscriber image_sub_;
  ros::Subscriber info_sub_, depth_sub_;
  ros::ServiceServer reset_srv_, pause_srv_, resume_srv_;
  std::shared_ptr<tf2_ros::Buffer> tf_buffer_;
  std::unique_ptr<tf2_ros::TransformListener> tf_listener_;

  // Latest calibrated intrinsics and a few recent depth images (matched to images by stamp).
  std::mutex inputs_mutex_;
  sensor_msgs::CameraInfoConstPtr camera_info_;
  std::deque<sensor_msgs::ImageConstPtr> depths_;
  ros::Time last_stamp_;
  int width_ = 0, height_ = 0;
  std::int64_t next_index_ = 0;

  // Callback -> worker queue (drop-oldest). Ground truth (TF, depth) is attached by the worker,
  // which may wait for TF; the callback never does.
  struct Pending {
    carve::Frame frame;
    std_msgs::Header header;
  };
  std::mutex queue_mutex_;
  std::condition_variable queue_cv_;
  std::deque<Pending> queue_;
  bool reset_requested_ = false;
  bool stop_ = false;
  std::atomic<bool> paused_{false};
  bool flushed_ = true;            // worker thread only
  std::string last_camera_frame_;  // worker thread only
  std::thread worker_;
};

CarveNodelet::~CarveNodelet() {
  {
    std::lock_guard<std::mutex> lock(queue_mutex_);
    stop_ = true;
  }
  queue_cv_.notify_all();
  if (worker_.joinable()) worker_.join();
}

void CarveNodelet::onInit() {
  ros::NodeHandle& nh = getNodeHandle();
  ros::NodeHandle& pnh = getPrivateNodeHandle();
  std::string error;
  config_ = loadCarveNodeletConfig(pnh, &error);
  for (const auto& key : unknownParams(pnh, carveNodeletParams())) {
    NODELET_WARN("unknown parameter ~%s (ignored; config/carve.yaml lists the valid ones)",
                 key.c_str());
  }
  if (error.empty()) error = validate(config_);
  if (error.empty()) {
    try {
      engine_ = carve::stream::makeWindowEngine(config_.engine);
      pipeline_ = std::make_unique<carve::stream::Pipeline>(config_.pipeline, *engine_);
    } catch (const std::exception& e) {
      error = e.what();
    }
  }

  health_ = std::make_unique<HealthMonitor>(config_.image_timeout_s);
  if (!error.empty()) {
    // Stay up, visibly broken: the manager and the other nodelets keep running.
    health_->setFatal(error);
    NODELET_ERROR("not running: %s", error.c_str());
  }
  diagnostics_ = std::make_unique<diagnostic_updater::Updater>(nh, pnh, getName());
  diagnostics_->setHardwareID("carve");
  diagnostics_->add("pipeline", [this](diagnostic_updater::DiagnosticStatusWrapper& status) {
    health_->report(status);
  });
  diagnostics_timer_ = nh.createWallTimer(
      ros::WallDuration(1.0), [this](const ros::WallTimerEvent&) { diagnostics_->force_update(); });

  image_transport_ = std::make_unique<image_transport::ImageTransport>(nh);
  image_sub_ = image_transport_->subscribe(topics::kImage, 4, &CarveNodelet::imageCallback, this);
  health_->setInputTopic(image_sub_.getTopic());
  if (!pipeline_) return;

  publisher_ = std::make_unique<WindowPublisher>(nh, config_);
  info_sub_ = nh.subscribe(topics::kCameraInfo, 2, &CarveNodelet::cameraInfoCallback, this);
  depth_sub_ = nh.subscribe(topics::kMetricDepth, 4, &CarveNodelet::depthCallback, this);
  reset_srv_ = pnh.advertiseService("reset", &CarveNodelet::resetService, this);
  pause_srv_ = pnh.advertiseService("pause", &CarveNodelet::pauseService, this);
  resume_srv_ = pnh.advertiseService("resume", &CarveNodelet::resumeService, this);
  const bool needs_tf =
      config_.engine.kind == "groundtruth" || !config_.odom_frame.empty() ||
      config_.pipeline.scale.mode == carve::stream::ScaleMode::kExternalTrajectory;
  if (needs_tf) {
    tf_buffer_ = std::make_shared<tf2_ros::Buffer>(ros::Duration(30.0));
    tf_listener_ = std::make_unique<tf2_ros::TransformListener>(*tf_buffer_);
    publisher_->setTfBuffer(tf_buffer_);
  }
  worker_ = std::thread(&CarveNodelet::workerLoop, this);
  NODELET_INFO("CarveNodelet: engine %s, windows of %d (%d shared), listening on %s",
               engine_->name().c_str(), config_.pipeline.windows.window_size,
               config_.pipeline.windows.overlap, image_sub_.getTopic().c_str());
}

void CarveNodelet::cameraInfoCallback(const sensor_msgs::CameraInfoConstPtr& info) {
  std::lock_guard<std::mutex> lock(inputs_mutex_);
  camera_info_ = info;
  health_->setCalibratedCamera(fromCameraInfo(*info));
}

void CarveNodelet::depthCallback(const sensor_msgs::ImageConstPtr& depth) {
  std::lock_guard<std::mutex> lock(inputs_mutex_);
  depths_.push_back(depth);
  while (depths_.size() > 30) depths_.pop_front();
}

bool CarveNodelet::fillGroundTruth(const std_msgs::Header& header, carve::Frame& frame) {
  auto& gt = frame.ground_truth;
  const bool needs_depth = config_.engine.kind == "groundtruth" ||
                           config_.pipeline.scale.mode == carve::stream::ScaleMode::kMetricDepth;
  // The depth image of the same stamp may still be on its way: wait for it a little.
  const ros::WallTime deadline = ros::WallTime::now() + ros::WallDuration(config_.tf_timeout_s);
  while (needs_depth) {
    {
      std::lock_guard<std::mutex> lock(inputs_mutex_);
      for (const auto& depth : depths_) {
        if (depth->header.stamp == header.stamp) gt.depth_m = toDepthMetres(*depth);
      }
    }
    if (!gt.depth_m.empty() || ros::WallTime::now() > deadline) break;
    ros::WallDuration(0.005).sleep();
  }
  {
    std::lock_guard<std::mutex> lock(inputs_mutex_);
    if (camera_info_) gt.camera = fromCameraInfo(*camera_info_);
  }
  const bool needs_pose =
      config_.engine.kind == "groundtruth" ||
      config_.pipeline.scale.mode == carve::stream::ScaleMode::kExternalTrajectory;
  if (needs_pose && tf_buffer_) {
    const std::string target =
        config_.engine.kind == "groundtruth" ? config_.gt_world_frame : config_.odom_frame;
    const std::string source =
        config_.engine.kind == "groundtruth" ? config_.gt_camera_frame : header.frame_id;
    try {
      const auto tf = tf_buffer_->lookupTransform(target, source, header.stamp,
                                                  ros::Duration(config_.tf_timeout_s));
      gt.T_W_C = fromTransform(tf.transform);
    } catch (const tf2::TransformException& e) {
      health_->noteTfMissing(target + " -> " + source + ": " + e.what());
      return false;
    }
  }
  if (config_.engine.kind == "groundtruth") {
    if (gt.depth_m.empty()) {
      health_->noteBadInput("no metric depth with the stamp of the image on " +
                            image_sub_.getTopic() + " (groundtruth engine needs " +
                            depth_sub_.getTopic() + ")");
      return false;
    }
    if (!gt.camera) {
      health_->noteBadInput("no CameraInfo on " + info_sub_.getTopic() +
                            " yet (groundtruth engine needs intrinsics)");
      return false;
    }
  }
  return true;
}

void CarveNodelet::imageCallback(const sensor_msgs::ImageConstPtr& image) {
  health_->noteImage(image->header.stamp.toSec());
  if (!pipeline_ || paused_) return;
  carve::Frame frame;
  try {
    frame.rgb = toRgb(*image);
  } catch (const carve::Error& e) {
    health_->noteBadInput(image_sub_.getTopic() + ": " + e.what());
    NODELET_ERROR_THROTTLE(5.0, "dropping image on %s: %s", image_sub_.getTopic().c_str(),
                           e.what());
    return;
  }
  bool reset = false;
  {
    std::lock_guard<std::mutex> lock(inputs_mutex_);
    if (!last_stamp_.isZero() &&
        image->header.stamp + ros::Duration(config_.time_jump_back_s) < last_stamp_) {
      NODELET_WARN("time jumped back by %.1f s on %s (bag loop?): resetting the pipeline",
                   (last_stamp_ - image->header.stamp).toSec(), image_sub_.getTopic().c_str());
      reset = true;
    }
    if (width_ != 0 && (width_ != frame.rgb.cols || height_ != frame.rgb.rows)) {
      NODELET_WARN_ONCE(
          "image size changed from %dx%d to %dx%d on %s: starting a new window sequence", width_,
          height_, frame.rgb.cols, frame.rgb.rows, image_sub_.getTopic().c_str());
      reset = true;
    }
    width_ = frame.rgb.cols;
    height_ = frame.rgb.rows;
    last_stamp_ = image->header.stamp;
    frame.index = next_index_++;
  }
  frame.stamp_ns = static_cast<std::int64_t>(image->header.stamp.toNSec());
  frame.name = image->header.frame_id.empty() ? "carve_camera_optical" : image->header.frame_id;
  std::lock_guard<std::mutex> lock(queue_mutex_);
  if (reset) {
    queue_.clear();
    reset_requested_ = true;
  }
  if (static_cast<int>(queue_.size()) >= config_.queue_size) {
    queue_.pop_front();
    health_->noteDropped();
  }
  queue_.push_back(Pending{std::move(frame), image->header});
  queue_cv_.notify_one();
}

void CarveNodelet::workerLoop() {
  while (true) {
    Pending pending;
    bool reset = false;
    {
      std::unique_lock<std::mutex> lock(queue_mutex_);
      const bool woken =
          queue_cv_.wait_for(lock, std::chrono::duration<double>(config_.image_timeout_s),
                             [this] { return stop_ || reset_requested_ || !queue_.empty(); });
      if (stop_) return;
      if (!woken) {
        // The stream went quiet (end of a bag, camera stopped): finish the tail window once.
        lock.unlock();
        if (!flushed_) publishResults(pipeline_->flush(), last_camera_frame_);
        flushed_ = true;
        continue;
      }
      reset = reset_requested_;
      reset_requested_ = false;
      if (!reset) {
        pending = std::move(queue_.front());
        queue_.pop_front();
      }
    }
    if (reset) {
      pipeline_->reset();
      publisher_->reset();
      health_->noteReset();
      continue;
    }
    try {
      if (!fillGroundTruth(pending.header, pending.frame)) continue;
      last_camera_frame_ = config_.camera_frame.empty() ? pending.frame.name : config_.camera_frame;
      flushed_ = false;
      publishResults(pipeline_->push(std::move(pending.frame)), last_camera_frame_);
    } catch (const std::exception& e) {
      // A failing window must not take the map with it: count, report, go on.
      health_->noteBadInput(std::string("pipeline: ") + e.what());
      NODELET_ERROR_THROTTLE(5.0, "window failed: %s", e.what());
    }
  }
}

void CarveNodelet::publishResults(const std::vector<carve::stream::WindowResult>& results,
                                  const std::string& camera_frame) {
  for (const auto& result : results) {
    const double publish_ms = publisher_->publish(result, camera_frame, pipeline_->scale());
    health_->noteWindow(result, publish_ms, pipeline_->stats());
  }
}

bool CarveNodelet::resetService(std_srvs::Trigger::Request&,
                                std_srvs::Trigger::Response& response) {
  {
    std::lock_guard<std::mutex> lock(queue_mutex_);
    queue_.clear();
    reset_requested_ = true;
  }
  queue_cv_.notify_one();
  response.success = true;
  response.message = "pipeline reset: trajectory, path and windows cleared";
  return true;
}

bool CarveNodelet::pauseService(std_srvs::Trigger::Request&,
                                std_srvs::Trigger::Response& response) {
  paused_ = true;
  health_->setPaused(true);
  response.success = true;
  response.message = "paused: incoming images are ignored until ~resume";
  return true;
}

bool CarveNodelet::resumeService(std_srvs::Trigger::Request&,
                                 std_srvs::Trigger::Response& response) {
  paused_ = false;
  health_->setPaused(false);
  response.success = true;
  response.message = "resumed";
  return true;
}

}  // namespace carve_ros

PLUGINLIB_EXPORT_CLASS(carve_ros::CarveNodelet, nodelet::Nodelet)
