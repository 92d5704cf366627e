#include "carve_ros/ros/input_synchronizer.h"

#include <algorithm>

#include "carve_ros/core/common/camera_intrinsics.h"
#include "carve_ros/ros/compressed_conversions.h"
#include "carve_ros/ros/conversions.h"
#include "carve_ros/ros/topics.h"

namespace carve_ros {
namespace {

// tf2's answers to addTransformableRequest that are not a handle to wait on.
constexpr std::size_t kMaxWaitingForTf = 64;

}  // namespace

InputNeeds InputNeeds::from(const CarveNodeletConfig& config) {
  using carve::stream::ScaleMode;
  const bool ground_truth = config.engine.engineKind() == carve::stream::EngineKind::kGroundTruth;
  InputNeeds needs;
  needs.depth = ground_truth || config.pipeline.scale.mode == ScaleMode::kMetricDepth;
  needs.camera_info =
      ground_truth || config.pipeline.intrinsics.mode == carve::stream::IntrinsicsMode::kCalibrated;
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
      log_name_(std::move(log_name)),
      camera_matrix_(config.rectified ? carve::CameraMatrix::kP : carve::CameraMatrix::kK),
      pairing_tolerance_s_(
          std::max(needs_.depth ? config.depth_sync_tolerance_s : 0.0,
                   needs_.camera_info ? config.camera_info_sync_tolerance_s : 0.0)) {
  if (needs_.pose && tf_buffer_) {
    tf_waiter_ = std::make_unique<TfWaiter>(nh, tf_buffer_, config.tf_timeout_s, kMaxWaitingForTf);
  }
  // The pairing first: a message must find it in place.
  const ros::Duration tolerance(pairing_tolerance_s_);
  if (needs_.depth && needs_.camera_info) {
    image_depth_info_sync_ = std::make_unique<message_filters::Synchronizer<ImageDepthInfoPolicy>>(
        ImageDepthInfoPolicy(10), valid_images_, valid_depths_, valid_infos_);
    image_depth_info_sync_->setMaxIntervalDuration(tolerance);
    image_depth_info_sync_->registerCallback(&InputSynchronizer::onSet, this);
  } else if (needs_.depth) {
    image_depth_sync_ = std::make_unique<message_filters::Synchronizer<ImageDepthPolicy>>(
        ImageDepthPolicy(10), valid_images_, valid_depths_);
    image_depth_sync_->setMaxIntervalDuration(tolerance);
    image_depth_sync_->registerCallback(&InputSynchronizer::onImageDepth, this);
  } else if (needs_.camera_info) {
    image_info_sync_ = std::make_unique<message_filters::Synchronizer<ImageInfoPolicy>>(
        ImageInfoPolicy(10), valid_images_, valid_infos_);
    image_info_sync_->setMaxIntervalDuration(tolerance);
    image_info_sync_->registerCallback(&InputSynchronizer::onImageInfo, this);
  } else {
    valid_images_.registerCallback(
        [this](const sensor_msgs::ImageConstPtr& image) { onSet(image, nullptr, nullptr); });
  }

  info_sub_ = nh.subscribe(topics::kCameraInfo, 4, &InputSynchronizer::cameraInfoIn, this);
  info_topic_ = info_sub_.getTopic();
  if (needs_.depth) {
    if (config_.depth_transport == DepthTransportKind::kCompressedDepth) {
      depth_sub_ = nh.subscribe(nh.resolveName(topics::kMetricDepth) + "/compressedDepth", 4,
                                &InputSynchronizer::compressedDepthIn, this);
    } else {
      depth_sub_ = nh.subscribe(topics::kMetricDepth, 4, &InputSynchronizer::depthIn, this);
    }
    depth_topic_ = depth_sub_.getTopic();
  }
  if (config_.transport == ImageTransportKind::kCompressed) {
    // image_transport's naming (<image>/compressed), decoded here: Debian has no plugin for it.
    compressed_sub_ = nh.subscribe(nh.resolveName(topics::kImage) + "/compressed", 4,
                                   &InputSynchronizer::compressedColourIn, this);
    image_topic_ = compressed_sub_.getTopic();
  } else {
    image_transport_ = std::make_unique<image_transport::ImageTransport>(nh);
    image_sub_ = image_transport_->subscribe(topics::kImage, 4, &InputSynchronizer::colourIn, this);
    image_topic_ = image_sub_.getTopic();
  }
  if (needs_.depth) partners_ = depth_topic_;
  if (needs_.camera_info) partners_ += (partners_.empty() ? "" : " and ") + info_topic_;
}

InputSynchronizer::~InputSynchronizer() { shutdown(); }

void InputSynchronizer::shutdown() {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    if (shut_down_) return;
    shut_down_ = true;
  }
  image_sub_.shutdown();
  compressed_sub_.shutdown();
  depth_sub_.shutdown();
  info_sub_.shutdown();
  if (tf_waiter_) tf_waiter_->shutdown();
}

std::string InputSynchronizer::imageTopic() const { return image_topic_; }

// Every entry point is a roscpp callback: nothing may escape (it would end the whole manager).

void InputSynchronizer::colourIn(const sensor_msgs::ImageConstPtr& image) try {
  health_.noteImage();
  try {
    checkImageMessage(*image, carve::ImageUse::kColour);
  } catch (const std::exception& e) {
    drop(image_topic_, e.what());
    return;
  }
  admitImage(image);
} catch (const std::exception& e) {
  health_.noteError(std::string("image callback: ") + e.what());
}

void InputSynchronizer::compressedColourIn(const sensor_msgs::CompressedImageConstPtr& image) try {
  health_.noteImage();
  cv::Mat rgb;
  try {
    rgb = toRgb(*image);
  } catch (const std::exception& e) {
    drop(image_topic_, e.what());
    return;
  }
  // Decoded once into an rgb8 message: from here on it is a raw image like any other.
  admitImage(toRgbImage(rgb, image->header));
} catch (const std::exception& e) {
  health_.noteError(std::string("compressed image callback: ") + e.what());
}

void InputSynchronizer::admitImage(const sensor_msgs::ImageConstPtr& image) {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    ++images_in_;
  }
  valid_images_.add(image);
}

void InputSynchronizer::depthIn(const sensor_msgs::ImageConstPtr& depth) try {
  try {
    checkImageMessage(*depth, carve::ImageUse::kDepth);
  } catch (const std::exception& e) {
    drop(depth_topic_, e.what());
    return;
  }
  valid_depths_.add(depth);
} catch (const std::exception& e) {
  health_.noteError(std::string("depth callback: ") + e.what());
}

void InputSynchronizer::compressedDepthIn(const sensor_msgs::CompressedImageConstPtr& depth) try {
  cv::Mat metres;
  try {
    metres = toDepthMetres(*depth);
  } catch (const std::exception& e) {
    drop(depth_topic_, e.what());
    return;
  }
  valid_depths_.add(toFloatImage(metres, depth->header));
} catch (const std::exception& e) {
  health_.noteError(std::string("compressed depth callback: ") + e.what());
}

void InputSynchronizer::cameraInfoIn(const sensor_msgs::CameraInfoConstPtr& info) try {
  carve::geometry::PinholeCamera camera;
  try {
    camera = fromCameraInfo(*info, camera_matrix_);
  } catch (const std::exception& e) {
    drop(info_topic_, e.what());
    return;
  }
  warnAboutDistortion(*info);
  health_.setCalibratedCamera(camera);
  {
    std::lock_guard<std::mutex> lock(mutex_);
    camera_ = camera;
  }
  if (needs_.camera_info) valid_infos_.add(info);
} catch (const std::exception& e) {
  health_.noteError(std::string("camera_info callback: ") + e.what());
}

void InputSynchronizer::warnAboutDistortion(const sensor_msgs::CameraInfo& info) {
  std::string warning;
  const std::string distortion = carve::distortionDescription(cameraInfoFields(info));
  if (config_.rectified && !distortion.empty() &&
      !carve::rectifiableDistortionModel(info.distortion_model)) {
    warning = info_topic_ + " has " + distortion +
              ", a model image_proc/rectify cannot undo (plumb_bob, rational_polynomial, "
              "equidistant): the images keep their distortion";
  } else if (!config_.rectified && !distortion.empty()) {
    warning = info_topic_ + " has " + distortion +
              ": the images are used distorted, as a pinhole camera (launch with rectify:=true)";
  }
  std::lock_guard<std::mutex> lock(mutex_);
  if (warning != distortion_warned_) {
    distortion_warned_ = warning;
    health_.setCameraWarning(warning);
    if (!warning.empty()) ROS_WARN_NAMED(log_name_, "%s", warning.c_str());
  }
}

void InputSynchronizer::onSet(const sensor_msgs::ImageConstPtr& image,
                              const sensor_msgs::ImageConstPtr& depth,
                              const sensor_msgs::CameraInfoConstPtr& info) try {
  if (!partners_.empty()) {
    std::uint64_t unpaired = 0;
    {
      std::lock_guard<std::mutex> lock(mutex_);
      ++paired_;
      unpaired = images_in_ - std::min(images_in_, paired_);
    }
    health_.notePairing(unpaired, partners_, pairing_tolerance_s_);
  }
  carve::Frame frame;
  if (!assemble(*image, depth.get(), info.get(), &frame)) return;
  completeWithPose(std::move(frame), image->header);
} catch (const std::exception& e) {
  health_.noteError(std::string("image set: ") + e.what());
}

void InputSynchronizer::onImageDepth(const sensor_msgs::ImageConstPtr& image,
                                     const sensor_msgs::ImageConstPtr& depth) {
  onSet(image, depth, nullptr);
}

void InputSynchronizer::onImageInfo(const sensor_msgs::ImageConstPtr& image,
                                    const sensor_msgs::CameraInfoConstPtr& info) {
  onSet(image, nullptr, info);
}

bool InputSynchronizer::assemble(const sensor_msgs::Image& image, const sensor_msgs::Image* depth,
                                 const sensor_msgs::CameraInfo* info, carve::Frame* frame) {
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
  if (info) {
    // Checked (and warned about) on arrival: only valid ones are paired.
    frame->ground_truth.camera = fromCameraInfo(*info, camera_matrix_);
  } else {
    std::lock_guard<std::mutex> lock(mutex_);
    frame->ground_truth.camera = camera_;
  }
  // The pipeline's ~intrinsics decides whether the calibration is used.
  frame->calibration = frame->ground_truth.camera;
  return true;
}

void InputSynchronizer::completeWithPose(carve::Frame&& frame, const std_msgs::Header& header) {
  if (!needs_.pose) {
    deliver(std::move(frame), header);
    return;
  }
  if (!tf_waiter_) return;
  // std::function needs a copyable callable: the frame travels behind a shared pointer.
  auto waiting = std::make_shared<carve::Frame>(std::move(frame));
  TfWaiter::Request request;
  request.target = needs_.pose_target;
  request.source = needs_.pose_source.empty() ? header.frame_id : needs_.pose_source;
  request.stamp = header.stamp;
  request.ready = [this, waiting, header](const geometry_msgs::TransformStamped& T_target_source) {
    waiting->ground_truth.T_W_C = fromTransform(T_target_source.transform);
    deliver(std::move(*waiting), header);
  };
  request.missing = [this](const std::string& why) { tfMissing(why); };
  tf_waiter_->wait(std::move(request));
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
