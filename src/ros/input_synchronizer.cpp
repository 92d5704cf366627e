#include "carve_ros/ros/input_synchronizer.h"

#include "carve_ros/ros/conversions.h"
#include "carve_ros/ros/topics.h"

namespace carve_ros {
namespace {

// tf2's answers to addTransformableRequest that are not a handle to wait on.
constexpr tf2::TransformableRequestHandle kTransformableNow = 0;
constexpr tf2::TransformableRequestHandle kNeverTransformable = 0xffffffffffffffffULL;
constexpr std::size_t kMaxWaitingForTf = 64;

}  // namespace

InputNeeds InputNeeds::from(const CarveNodeletConfig& config) {
  using carve::stream::ScaleMode;
  const bool ground_truth = config.engine.engineKind() == carve::stream::EngineKind::kGroundTruth;
  InputNeeds needs;
  needs.depth = ground_truth || config.pipeline.scale.mode == ScaleMode::kMetricDepth;
  needs.camera_info = ground_truth;
  needs.pose = ground_truth || config.pipeline.scale.mode == ScaleMode::kExternalTrajectory;
  needs.pose_target = ground_truth ? config.gt_world_frame : config.odom_frame;
  needs.pose_source = ground_truth ? config.gt_camera_frame : std::string();
  return needs;
}

InputSynchronizer::InputSynchronizer(ros::NodeHandle& nh, const CarveNodeletConfig& config,
                                     std::shared_ptr<tf2_ros::Buffer> tf_buffer,
                                     HealthMonitor& health, FrameCallback on_frame,
                                     std::string log_name)
    : config_(config),
      needs_(InputNeeds::from(config)),
      tf_buffer_(std::move(tf_buffer)),
      health_(health),
      on_frame_(std::move(on_frame)),
      log_name_(std::move(log_name)) {
  image_transport_ = std::make_unique<image_transport::ImageTransport>(nh);
  info_sub_ = nh.subscribe(topics::kCameraInfo, 2, &InputSynchronizer::cameraInfoCallback, this);
  info_topic_ = info_sub_.getTopic();
  if (needs_.pose && tf_buffer_) {
    tf_callback_ = tf_buffer_->addTransformableCallback(
        [this](tf2::TransformableRequestHandle request, const std::string&, const std::string&,
               ros::Time, tf2::TransformableResult result) { onTransformable(request, result); });
  }
  if (!needs_.depth) {
    image_sub_ =
        image_transport_->subscribe(topics::kImage, 4, &InputSynchronizer::imageCallback, this);
    image_topic_ = image_sub_.getTopic();
    return;
  }
  image_filter_.subscribe(*image_transport_, topics::kImage, 4);
  depth_filter_.subscribe(nh, topics::kMetricDepth, 4);
  image_topic_ = image_filter_.getTopic();
  depth_topic_ = depth_filter_.getTopic();
  image_filter_.registerCallback([this](const sensor_msgs::ImageConstPtr& image) {
    health_.noteImage();
    try {
      checkImageMessage(*image, carve::ImageUse::kColour);
    } catch (const std::exception& e) {
      drop(image_topic_, e.what());
      return;
    }
    {
      std::lock_guard<std::mutex> lock(mutex_);
      ++images_in_;
    }
    valid_images_.add(image);
  });
  depth_filter_.registerCallback([this](const sensor_msgs::ImageConstPtr& depth) {
    try {
      checkImageMessage(*depth, carve::ImageUse::kDepth);
    } catch (const std::exception& e) {
      drop(depth_topic_, e.what());
      return;
    }
    valid_depths_.add(depth);
  });
  sync_ = std::make_unique<message_filters::Synchronizer<SyncPolicy>>(SyncPolicy(10), valid_images_,
                                                                      valid_depths_);
  sync_->setMaxIntervalDuration(ros::Duration(config_.depth_sync_tolerance_s));
  sync_->registerCallback(&InputSynchronizer::imageDepthCallback, this);
}

InputSynchronizer::~InputSynchronizer() { shutdown(); }

void InputSynchronizer::shutdown() {
  std::map<tf2::TransformableRequestHandle, Waiting> waiting;
  {
    std::lock_guard<std::mutex> lock(mutex_);
    if (shut_down_) return;
    shut_down_ = true;
    waiting.swap(waiting_);
  }
  image_sub_.shutdown();
  image_filter_.unsubscribe();
  depth_filter_.unsubscribe();
  info_sub_.shutdown();
  if (tf_buffer_) {
    for (const auto& entry : waiting) tf_buffer_->cancelTransformableRequest(entry.first);
    // Blocks until a running callback has returned (tf2 holds its callbacks mutex while calling).
    if (tf_callback_) tf_buffer_->removeTransformableCallback(*tf_callback_);
  }
}

std::string InputSynchronizer::imageTopic() const { return image_topic_; }

void InputSynchronizer::cameraInfoCallback(const sensor_msgs::CameraInfoConstPtr& info) {
  try {
    const carve::geometry::PinholeCamera camera = fromCameraInfo(*info);
    health_.setCalibratedCamera(camera);
    std::lock_guard<std::mutex> lock(mutex_);
    camera_ = camera;
  } catch (const std::exception& e) {
    drop(info_topic_, e.what());
  }
}

void InputSynchronizer::imageCallback(const sensor_msgs::ImageConstPtr& image) {
  health_.noteImage();
  try {
    carve::Frame frame;
    if (!assemble(*image, nullptr, &frame)) return;
    completeWithPose(std::move(frame), image->header);
  } catch (const std::exception& e) {
    // A roscpp callback: nothing may escape (it would end the whole manager).
    health_.noteError(std::string("image callback: ") + e.what());
  }
}

void InputSynchronizer::imageDepthCallback(const sensor_msgs::ImageConstPtr& image,
                                           const sensor_msgs::ImageConstPtr& depth) {
  std::uint64_t unpaired = 0;
  {
    std::lock_guard<std::mutex> lock(mutex_);
    ++paired_;
    unpaired = images_in_ - std::min(images_in_, paired_);
  }
  health_.notePairing(unpaired, depth_topic_, config_.depth_sync_tolerance_s);
  try {
    carve::Frame frame;
    if (!assemble(*image, depth.get(), &frame)) return;
    completeWithPose(std::move(frame), image->header);
  } catch (const std::exception& e) {
    health_.noteError(std::string("image + depth callback: ") + e.what());
  }
}

bool InputSynchronizer::assemble(const sensor_msgs::Image& image, const sensor_msgs::Image* depth,
                                 carve::Frame* frame) {
  try {
    frame->rgb = toRgb(image);
  } catch (const std::exception& e) {
    drop(image_topic_, e.what());
    return false;
  }
  if (depth) {
    try {
      frame->ground_truth.depth_m = toDepthMetres(*depth);
    } catch (const std::exception& e) {
      drop(depth_topic_, e.what());
      return false;
    }
  }
  frame->stamp_ns = static_cast<std::int64_t>(image.header.stamp.toNSec());
  frame->name = image.header.frame_id.empty() ? "carve_camera_optical" : image.header.frame_id;
  {
    std::lock_guard<std::mutex> lock(mutex_);
    frame->ground_truth.camera = camera_;
  }
  if (needs_.camera_info && !frame->ground_truth.camera) {
    drop(info_topic_,
         "no valid CameraInfo yet (the groundtruth engine needs the "
         "calibrated intrinsics)");
    return false;
  }
  return true;
}

void InputSynchronizer::completeWithPose(carve::Frame&& frame, const std_msgs::Header& header) {
  if (!needs_.pose) {
    deliver(std::move(frame), header);
    return;
  }
  if (!tf_buffer_) return;
  const std::string source = needs_.pose_source.empty() ? header.frame_id : needs_.pose_source;
  std::unique_lock<std::mutex> lock(mutex_);
  if (shut_down_) return;
  // Registered under our lock: a callback for this handle waits for it, then finds the entry.
  const tf2::TransformableRequestHandle request =
      tf_buffer_->addTransformableRequest(*tf_callback_, needs_.pose_target, source, header.stamp);
  if (request == kNeverTransformable) {
    lock.unlock();
    tfMissing(needs_.pose_target + " -> " + source + " at " + std::to_string(header.stamp.toSec()) +
              ": older than the TF buffer");
    return;
  }
  if (request != kTransformableNow) {
    if (waiting_.size() >= kMaxWaitingForTf) {
      tf_buffer_->cancelTransformableRequest(waiting_.begin()->first);
      waiting_.erase(waiting_.begin());
      lock.unlock();
      tfMissing(needs_.pose_target + " -> " + source + ": too many frames waiting");
      lock.lock();
    }
    waiting_.emplace(request,
                     Waiting{std::move(frame), header, needs_.pose_target, source,
                             ros::WallTime::now() + ros::WallDuration(config_.tf_timeout_s)});
    return;
  }
  lock.unlock();
  try {
    frame.ground_truth.T_W_C = fromTransform(
        tf_buffer_->lookupTransform(needs_.pose_target, source, header.stamp).transform);
  } catch (const tf2::TransformException& e) {
    tfMissing(needs_.pose_target + " -> " + source + ": " + e.what());
    return;
  }
  deliver(std::move(frame), header);
}

void InputSynchronizer::onTransformable(tf2::TransformableRequestHandle request,
                                        tf2::TransformableResult result) {
  Waiting waiting;
  {
    std::lock_guard<std::mutex> lock(mutex_);
    const auto it = waiting_.find(request);
    if (it == waiting_.end() || shut_down_) return;
    waiting = std::move(it->second);
    waiting_.erase(it);
  }
  if (result != tf2::TransformAvailable) {
    tfMissing(waiting.target + " -> " + waiting.source + ": no transform at " +
              std::to_string(waiting.header.stamp.toSec()));
    return;
  }
  try {
    waiting.frame.ground_truth.T_W_C = fromTransform(
        tf_buffer_->lookupTransform(waiting.target, waiting.source, waiting.header.stamp)
            .transform);
    deliver(std::move(waiting.frame), waiting.header);
  } catch (const std::exception& e) {
    // This runs on the TF listener's thread: nothing may escape.
    tfMissing(waiting.target + " -> " + waiting.source + ": " + e.what());
  }
}

void InputSynchronizer::expireWaiting() {
  const ros::WallTime now = ros::WallTime::now();
  std::vector<std::string> expired;
  {
    std::lock_guard<std::mutex> lock(mutex_);
    for (auto it = waiting_.begin(); it != waiting_.end();) {
      if (it->second.deadline < now) {
        if (tf_buffer_) tf_buffer_->cancelTransformableRequest(it->first);
        expired.push_back(it->second.target + " -> " + it->second.source + " at " +
                          std::to_string(it->second.header.stamp.toSec()));
        it = waiting_.erase(it);
      } else {
        ++it;
      }
    }
  }
  for (const auto& what : expired) {
    tfMissing(what + ": not within tf_timeout_s " + std::to_string(config_.tf_timeout_s) + " s");
  }
}

void InputSynchronizer::drop(const std::string& topic, const std::string& reason) {
  health_.noteBadInput(topic, reason);
  ROS_WARN_THROTTLE_NAMED(5.0, log_name_, "dropping a message on %s: %s", topic.c_str(),
                          reason.c_str());
}

void InputSynchronizer::tfMissing(const std::string& what) {
  health_.noteTfMissing(what);
  ROS_WARN_THROTTLE_NAMED(5.0, log_name_, "frame dropped, TF missing: %s", what.c_str());
}

void InputSynchronizer::deliver(carve::Frame&& frame, const std_msgs::Header& header) {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    if (shut_down_) return;
    frame.index = next_index_++;
  }
  on_frame_(std::move(frame), header);
}

}  // namespace carve_ros
