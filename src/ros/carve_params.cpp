#include "carve_ros/ros/carve_params.h"

#include <algorithm>
#include <cmath>

#include <ros/console.h>

#include "carve_ros/core/stream/window_size_planner.h"

namespace carve_ros {

using C = CarveNodeletConfig;
using carve::stream::alignMethodNames;
using carve::stream::calibratedDepthNames;
using carve::stream::confidenceThresholdNames;
using carve::stream::depthResolutionNames;
using carve::stream::intrinsicsModeNames;
using carve::stream::overlapPolicyNames;
using carve::stream::scaleModeNames;

const std::vector<std::pair<std::string, ImageTransportKind>>& imageTransportNames() {
  static const std::vector<std::pair<std::string, ImageTransportKind>> names = {
      {"raw", ImageTransportKind::kRaw}, {"compressed", ImageTransportKind::kCompressed}};
  return names;
}

const std::vector<std::pair<std::string, DepthTransportKind>>& depthTransportNames() {
  static const std::vector<std::pair<std::string, DepthTransportKind>> names = {
      {"raw", DepthTransportKind::kRaw}, {"compressedDepth", DepthTransportKind::kCompressedDepth}};
  return names;
}

namespace {

// ~window_size: an integer, or auto (chosen from the free memory at load time).
ParamEntry<C> windowSizeParam() {
  ParamEntry<C> entry;
  entry.name = "window_size";
  entry.doc =
      "frames per network window (GPU 16, CPU 8), or auto: the largest window (window_overlap + "
      "2 to 32) whose predicted peak fits in the device's free memory (README: Window size: auto)";
  entry.show = [](const C& c) {
    return c.window_size_auto ? std::string("auto") : showValue(c.pipeline.windows.window_size);
  };
  entry.load = [](const ros::NodeHandle& nh, C& c) {
    XmlRpc::XmlRpcValue raw;
    if (!nh.getParam("window_size", raw)) return std::string();
    return readWindowSize(raw, c);
  };
  return entry;
}

}  // namespace

std::string readWindowSize(XmlRpc::XmlRpcValue& raw, CarveNodeletConfig& config) {
  if (raw.getType() == XmlRpc::XmlRpcValue::TypeString && static_cast<std::string>(raw) == "auto") {
    config.window_size_auto = true;
    return "";
  }
  if (raw.getType() == XmlRpc::XmlRpcValue::TypeInt) {
    config.window_size_auto = false;
    config.pipeline.windows.window_size = static_cast<int>(raw);
    return "";
  }
  return "~window_size is " + describeParamValue(raw) + "; expected an integer or auto";
}

std::string resolveAutoWindowSize(CarveNodeletConfig& config, std::optional<double> free_bytes,
                                  std::string* reason) {
  if (!config.window_size_auto || !config.engine.validate().empty()) return "";
  auto& windows = config.pipeline.windows;
  if (config.engine.engineKind() == carve::stream::EngineKind::kGroundTruth) {
    if (reason) {
      *reason = "window_size auto = " + std::to_string(windows.window_size) +
                ": the groundtruth engine runs no network (the default is kept)";
    }
    return "";
  }
  try {
    const bool original =
        config.pipeline.output.resolution == carve::stream::DepthResolution::kOriginal;
    const carve::stream::EngineMemorySpec spec =
        carve::stream::engineMemorySpec(config.engine, original);
    carve::stream::WindowSizePlannerConfig planner;
    planner.overlap = windows.overlap;
    const carve::stream::WindowSizePlan plan =
        free_bytes ? carve::stream::planWindowSize(spec, *free_bytes, planner)
                   : carve::stream::planWindowSizeForDevice(spec, planner);
    windows.window_size = plan.window_size;
    if (reason) *reason = plan.reason;
  } catch (const std::exception& e) {
    return "~" + std::string(e.what());
  }
  return "";
}

const std::vector<ParamEntry<C>>& carveNodeletParams() {
  static const std::vector<ParamEntry<C>> table = {
      param<std::string, C>(
          "map_frame", [](C & c) -> auto& { return c.map_frame; },
          "fixed frame of the map, trajectory and clouds"),
      param<std::string, C>(
          "camera_frame", [](C & c) -> auto& { return c.camera_frame; },
          "camera optical frame; empty = the image's frame_id"),
      param<std::string, C>(
          "odom_frame", [](C & c) -> auto& { return c.odom_frame; },
          "with base_frame: publish map->odom through the robot's TF tree"),
      param<std::string, C>(
          "base_frame", [](C & c) -> auto& { return c.base_frame; },
          "robot base frame (see odom_frame)"),
      param<bool, C>(
          "publish_tf", [](C & c) -> auto& { return c.publish_tf; },
          "publish the estimated camera (or map->odom) transform"),
      param<std::string, C>(
          "map_alignment", [](C & c) -> auto& { return c.map_alignment; },
          "map frame: gravity (z up at the first camera), odom (= odom at the first frame), "
          "camera (the first optical frame), auto (odom when odom_frame is set, else gravity)"),
      param<std::string, C>(
          "engine", [](C & c) -> auto& { return c.engine.kind; },
          "network (weights) or groundtruth (depth topic + TF ground truth)"),
      param<std::string, C>(
          "weights", [](C & c) -> auto& { return c.engine.weights; },
          "model.safetensors of VGGT-1B or CARVE"),
      param<std::string, C>(
          "config", [](C & c) -> auto& { return c.engine.config; },
          "network config.json; empty = VGGT-1B"),
      param<std::string, C>(
          "key_mapping", [](C & c) -> auto& { return c.engine.key_mapping; },
          "JSON key mapping for a checkpoint with other tensor names"),
      param<std::string, C>(
          "device", [](C & c) -> auto& { return c.engine.device; }, "cpu, cuda or cuda:N"),
      param<std::string, C>(
          "dtype", [](C & c) -> auto& { return c.engine.dtype; },
          "backbone precision: fp32, bf16, fp16 (cuda only)"),
      param<int, C>(
          "threads", [](C & c) -> auto& { return c.engine.threads; },
          "CPU threads of each forward, set for the engine's thread only (the rest of the "
          "nodelet manager keeps its own); 0 = every core"),
      param<bool, C>(
          "tune_allocator", [](C & c) -> auto& { return c.engine.tune_allocator; },
          "keep freed memory in glibc's heap (faster CPU forwards); process-wide: the manager "
          "then never returns that memory to co-located nodelets"),
      param<std::string, C>(
          "gt_world_frame", [](C & c) -> auto& { return c.gt_world_frame; },
          "groundtruth engine: TF frame of the ground-truth world"),
      param<std::string, C>(
          "gt_camera_frame", [](C & c) -> auto& { return c.gt_camera_frame; },
          "groundtruth engine: TF frame of the ground-truth camera"),
      param<std::string, C>(
          "corrupt", [](C & c) -> auto& { return c.engine.corrupt; },
          "groundtruth engine: corruption, e.g. "
          "depth=0.02,trans=0.01,rot=0.5,fov=0.03,drift_rot=0.5,"
          "drift_scale=0.02,seed=1 (README: the corruption keys)"),
      enumParam<ImageTransportKind, C>(
          "transport", [](C & c) -> auto& { return c.transport; }, imageTransportNames(),
          "colour images: raw (image) or compressed (image/compressed, JPEG/PNG decoded here)"),
      enumParam<DepthTransportKind, C>(
          "depth_transport", [](C & c) -> auto& { return c.depth_transport; },
          depthTransportNames(),
          "metric depth: raw (metric_depth) or compressedDepth (metric_depth/compressedDepth)"),
      enumParam<carve::stream::IntrinsicsMode, C>(
          "intrinsics", [](C & c) -> auto& { return c.pipeline.intrinsics.mode; },
          intrinsicsModeNames(),
          "estimated (the network's FoV), calibrated (camera_info; images wait for it) or auto "
          "(calibrated once a valid camera_info arrived)"),
      enumParam<carve::stream::CalibratedDepth, C>(
          "calibrated_depth", [](C & c) -> auto& { return c.pipeline.intrinsics.depth; },
          calibratedDepthNames(),
          "how a prediction is re-expressed for the calibrated focal length: keep_depth "
          "(rescale the points laterally) or focal_ratio (scale depth by f_cal / f_net)"),
      param<bool, C>(
          "rectified", [](C & c) -> auto& { return c.rectified; },
          "the images come rectified by image_proc/rectify (launch: rectify:=true): the "
          "calibration is camera_info's P and its distortion no longer applies"),
      param<double, C>(
          "camera_info_sync_tolerance_s",
          [](C & c) -> auto& { return c.camera_info_sync_tolerance_s; },
          "intrinsics calibrated: camera_info pairs with the image closest in time within this"),
      param<bool, C>(
          "use_imu", [](C & c) -> auto& { return c.use_imu; },
          "map_alignment gravity: up from the accelerometer on imu (sensor_msgs/Imu, averaged "
          "over the first window, rotated through TF) instead of from the images"),
      param<int, C>(
          "queue_size", [](C & c) -> auto& { return c.queue_size; },
          "frames waiting for the engine; the oldest is dropped beyond"),
      param<double, C>(
          "image_timeout_s", [](C & c) -> auto& { return c.image_timeout_s; },
          "diagnostics warn when no image arrived for this long"),
      param<double, C>(
          "tf_timeout_s", [](C & c) -> auto& { return c.tf_timeout_s; },
          "how long an image waits for TF at its stamp"),
      param<double, C>(
          "time_jump_back_s", [](C & c) -> auto& { return c.time_jump_back_s; },
          "a stamp this far behind the previous one resets the pipeline (bag loop)"),
      param<double, C>(
          "depth_sync_tolerance_s", [](C & c) -> auto& { return c.depth_sync_tolerance_s; },
          "metric_depth is paired with the image closest in time within this (approximate time)"),
      param<int, C>(
          "max_rejected_windows", [](C & c) -> auto& { return c.pipeline.max_rejected_windows; },
          "after this many rejected windows in a row the chain restarts from the newest keyframes "
          "(a new segment, map kept); 0 = never"),
      param<int, C>(
          "max_path_length", [](C & c) -> auto& { return c.max_path_length; },
          "poses kept in the published path"),
      param<bool, C>(
          "loop_closure", [](C & c) -> auto& { return c.loop_closure; },
          "close loops on revisits: the path is republished corrected, MapCorrection on "
          "map_correction re-poses the OctoMap, later poses and TF follow the correction"),
      param<bool, C>(
          "relevel", [](C & c) -> auto& { return c.relevel; },
          "re-estimate the map's up from its horizontal surfaces as it grows and re-level once it "
          "moved past 3 deg (map_alignment gravity, not with use_imu): MapCorrection kind level"),
      windowSizeParam(),
      param<int, C>(
          "window_overlap", [](C & c) -> auto& { return c.pipeline.windows.overlap; },
          "frames shared with the previous window (GPU 4, CPU 2)"),
      param<double, C>(
          "keyframe_min_disparity_px",
          [](C & c) -> auto& { return c.pipeline.keyframes.min_disparity_px; },
          "mean optical-flow disparity (px at 518 width) a keyframe needs; 0 = every frame"),
      param<int, C>(
          "keyframe_max_interval", [](C & c) -> auto& { return c.pipeline.keyframes.max_interval; },
          "accept at least every N-th frame"),
      enumParam<carve::stream::AlignMethod, C>(
          "align_method", [](C & c) -> auto& { return c.pipeline.alignment.method; },
          alignMethodNames(), "how a window is aligned to the map through its shared frames"),
      enumParam<carve::stream::OverlapPolicy, C>(
          "overlap_policy", [](C & c) -> auto& { return c.pipeline.overlap_policy; },
          overlapPolicyNames(),
          "what a frame two windows saw is published with; fuse: the mean of their poses (a "
          "window's last overlap frames wait for the next window; first: no wait)"),
      enumParam<carve::stream::DepthResolution, C>(
          "output_resolution", [](C & c) -> auto& { return c.pipeline.output.resolution; },
          depthResolutionNames(), "resolution of the published depth and clouds"),
      enumParam<carve::stream::ConfidenceThreshold, C>(
          "confidence_mode", [](C & c) -> auto& { return c.pipeline.output.threshold_mode; },
          confidenceThresholdNames(), "how confidence_threshold is read"),
      param<double, C>(
          "confidence_threshold",
          [](C & c) -> auto& { return c.pipeline.output.confidence_threshold; },
          "depth pixels below it are NaN (absolute value, or percentile per frame)"),
      param<bool, C>(
          "use_consistency", [](C & c) -> auto& { return c.pipeline.output.use_consistency; },
          "also mask pixels where the point head disagrees with the depth"),
      enumParam<carve::stream::ScaleMode, C>(
          "scale_mode", [](C & c) -> auto& { return c.pipeline.scale.mode; }, scaleModeNames(),
          "where metric scale comes from"),
      param<double, C>(
          "fixed_scale", [](C & c) -> auto& { return c.pipeline.scale.fixed_scale; },
          "scale_mode fixed: metres per map unit"),
  };
  return table;
}

CarveNodeletConfig loadCarveNodeletConfig(const ros::NodeHandle& pnh, std::string* error) {
  CarveNodeletConfig config;
  for (const auto& entry : carveNodeletParams()) {
    const std::string problem = entry.load(pnh, config);
    if (!problem.empty() && error && error->empty()) *error = problem;
  }
  // The core keeps no more of the trajectory than the published path shows.
  config.pipeline.max_trajectory_length =
      static_cast<std::size_t>(std::max(1, config.max_path_length));
  // The network's point head (a second DPT head) feeds the depth/point consistency check only.
  config.engine.point_head = config.pipeline.output.use_consistency;
  // window_size auto, once, with the engine the parameters describe (before it is loaded).
  if ((!error || error->empty()) && config.window_size_auto) {
    std::string reason;
    const std::string problem = resolveAutoWindowSize(config, std::nullopt, &reason);
    if (problem.empty() && !reason.empty()) ROS_INFO("%s", reason.c_str());
    if (!problem.empty() && error) *error = problem;
  }
  return config;
}

carve::stream::MapAlignment resolvedMapAlignment(const CarveNodeletConfig& config) {
  if (config.map_alignment == "auto") {
    return config.odom_frame.empty() ? carve::stream::MapAlignment::kGravity
                                     : carve::stream::MapAlignment::kOdom;
  }
  return carve::stream::mapAlignmentFromName(config.map_alignment);
}

std::string validate(const CarveNodeletConfig& config) {
  // Engine kind, device, dtype: the core's names tables, one place (EngineSpec::validate).
  if (const std::string engine = config.engine.validate(); !engine.empty()) return "~" + engine;
  if (config.map_frame.empty() || config.map_frame[0] == '/')
    return "~map_frame '" + config.map_frame + "' must be non-empty and not start with '/'";
  if (!config.camera_frame.empty() && config.camera_frame[0] == '/')
    return "~camera_frame '" + config.camera_frame + "' must not start with '/'";
  if (!config.odom_frame.empty() != !config.base_frame.empty())
    return "~odom_frame and ~base_frame must be set together (got '" + config.odom_frame +
           "' and '" + config.base_frame + "')";
  std::string alignments = "auto";
  bool known_alignment = config.map_alignment == "auto";
  for (const auto& [name, mode] : carve::stream::mapAlignmentNames()) {
    alignments += ", " + name;
    known_alignment = known_alignment || config.map_alignment == name;
  }
  if (!known_alignment)
    return "~map_alignment is '" + config.map_alignment + "'; valid: " + alignments;
  if (config.map_alignment == "odom" && config.odom_frame.empty())
    return "~map_alignment odom needs ~odom_frame and ~base_frame";
  if (config.use_imu && resolvedMapAlignment(config) != carve::stream::MapAlignment::kGravity)
    return "~use_imu levels the map by gravity: it needs ~map_alignment gravity (or auto without "
           "~odom_frame), got '" +
           config.map_alignment + "'";
  if (config.queue_size < 1 || config.queue_size > 1000)
    return "~queue_size must be in [1, 1000], got " + std::to_string(config.queue_size);
  // Timing parameters: 0 would make the worker spin (and flush a window after every frame).
  const auto in_range = [](double value, double min_excl, double max_incl) {
    return std::isfinite(value) && value > min_excl && value <= max_incl;
  };
  if (!in_range(config.image_timeout_s, 0.0, 3600.0))
    return "~image_timeout_s must be in (0, 3600] s, got " + std::to_string(config.image_timeout_s);
  if (!in_range(config.tf_timeout_s, 0.0, 60.0))
    return "~tf_timeout_s must be in (0, 60] s, got " + std::to_string(config.tf_timeout_s);
  if (!in_range(config.time_jump_back_s, 0.0, 1e6))
    return "~time_jump_back_s must be > 0 s, got " + std::to_string(config.time_jump_back_s);
  if (!in_range(config.depth_sync_tolerance_s, 0.0, 1.0))
    return "~depth_sync_tolerance_s must be in (0, 1] s, got " +
           std::to_string(config.depth_sync_tolerance_s);
  if (!in_range(config.camera_info_sync_tolerance_s, 0.0, 1.0))
    return "~camera_info_sync_tolerance_s must be in (0, 1] s, got " +
           std::to_string(config.camera_info_sync_tolerance_s);
  if (config.max_path_length < 1) return "~max_path_length must be >= 1";
  if (config.pipeline.scale.mode == carve::stream::ScaleMode::kExternalTrajectory &&
      config.odom_frame.empty() &&
      config.engine.engineKind() != carve::stream::EngineKind::kGroundTruth)
    return "~scale_mode external_trajectory needs ~odom_frame (the trajectory is read from TF)";
  const std::string pipeline = config.pipeline.validate();
  if (!pipeline.empty()) return "pipeline: " + pipeline;
  return "";
}

}  // namespace carve_ros
