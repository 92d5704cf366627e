#pragma once

#include <optional>
#include <string>
#include <utility>
#include <vector>

#include <ros/node_handle.h>

#include "carve_ros/core/stream/calibration.h"
#include "carve_ros/core/stream/engine_factory.h"
#include "carve_ros/core/stream/map_alignment.h"
#include "carve_ros/core/stream/pipeline.h"
#include "carve_ros/ros/param_table.h"

namespace carve_ros {

// How the colour images arrive: sensor_msgs/Image on `image`, or sensor_msgs/CompressedImage
// (JPEG/PNG, as image_transport's compressed plugin writes it) on `image`/compressed, decoded in
// the nodelet (Debian ships no compressed image_transport plugin).
enum class ImageTransportKind { kRaw, kCompressed };
// {"raw", "compressed"}.
const std::vector<std::pair<std::string, ImageTransportKind>>& imageTransportNames();
// How metric depth arrives: raw on `metric_depth`, or `metric_depth`/compressedDepth (PNG).
enum class DepthTransportKind { kRaw, kCompressedDepth };
// {"raw", "compressedDepth"}.
const std::vector<std::pair<std::string, DepthTransportKind>>& depthTransportNames();

// Everything CarveNodelet reads from its private namespace (config/carve.yaml documents each).
struct CarveNodeletConfig {
  // Frames (REP 103/105).
  std::string map_frame = "map";
  std::string camera_frame;  // empty: the image's header.frame_id, else "carve_camera_optical"
  std::string odom_frame;    // set with base_frame to publish map->odom through the robot's TF
  std::string base_frame;
  bool publish_tf = true;
  // How the map frame sits on the first camera: auto (odom when odom_frame is set, else
  // gravity), gravity, odom or camera (carve::stream::MapAlignment).
  std::string map_alignment = "auto";

  // Engine: kind (network | groundtruth), weights, config, key_mapping, device, dtype,
  // threads, corrupt; handed as it is to carve::stream::makeWindowEngine.
  carve::stream::EngineSpec engine;
  // Ground-truth engine: poses from TF (gt_world_frame -> gt_camera_frame at the image stamp),
  // depth from the metric_depth topic, intrinsics from camera_info.
  std::string gt_world_frame = "world";
  std::string gt_camera_frame = "camera_gt";

  // Inputs.
  ImageTransportKind transport = ImageTransportKind::kRaw;
  DepthTransportKind depth_transport = DepthTransportKind::kRaw;
  // The images were rectified by image_proc/rectify: the calibration is CameraInfo's P, D = 0.
  bool rectified = false;
  double camera_info_sync_tolerance_s = 0.02;  // ~intrinsics calibrated: CameraInfo pairing
  // Gravity from an accelerometer (sensor_msgs/Imu on `imu`) for map_alignment gravity.
  bool use_imu = false;

  // Scheduling.
  int queue_size = 4;                    // drop-oldest queue between the callback and the engine
  double image_timeout_s = 5.0;          // diagnostics warn when no image arrived for this long
  double tf_timeout_s = 0.5;             // how long to wait for TF at an image stamp
  double time_jump_back_s = 1.0;         // a stamp this far behind the last one resets the pipeline
  double depth_sync_tolerance_s = 0.02;  // metric depth pairs with an image this close in time
  int max_path_length = 10000;           // poses kept in the published path
  // Loop closure (carve::loop::LoopCloser): revisits measured by the engine, a pose graph,
  // the path, poses, TF and MapCorrection corrected live.
  bool loop_closure = true;
  // Re-levelling (carve::geometry::UpEstimator): the map's up re-estimated from the horizontal
  // surfaces of every keyframe so far, corrected through the same path as a loop.
  bool relevel = true;

  // The streaming core (keyframes, windows, alignment, outputs, metric scale).
  carve::stream::PipelineConfig pipeline;
  // ~window_size auto: pipeline.windows.window_size is chosen from the engine device's free
  // memory when the config is loaded (resolveAutoWindowSize, stream/window_size_planner.h).
  bool window_size_auto = false;

  // A CPU-sized window by default (the nodelet's default device is cpu): 8 frames, 2 shared.
  CarveNodeletConfig() { pipeline.windows = carve::stream::WindowSchedulerConfig::cpuDefaults(); }
};

const std::vector<ParamEntry<CarveNodeletConfig>>& carveNodeletParams();

// Reads every entry of the table from pnh (defaults where unset). Invalid enum names are
// reported in *error (first one), the rest of the config is still read.
CarveNodeletConfig loadCarveNodeletConfig(const ros::NodeHandle& pnh, std::string* error);

// ~window_size as the server holds it: an integer, or the string "auto" (sets
// window_size_auto). Returns "" or an error naming ~window_size; config is unchanged on error.
std::string readWindowSize(XmlRpc::XmlRpcValue& raw, CarveNodeletConfig& config);

// With window_size_auto, sets pipeline.windows.window_size to the largest window whose predicted
// peak fits in free_bytes (nullopt: the free memory of ~device, read now) and says which and why
// in *reason. A no-op without auto, or when ~engine/~device/~dtype are invalid (validate()
// reports those). Returns "" or an error naming ~window_size (not even the smallest window fits,
// the free memory cannot be read).
std::string resolveAutoWindowSize(CarveNodeletConfig& config, std::optional<double> free_bytes,
                                  std::string* reason);

// map_alignment with "auto" resolved. Call on a validated config.
carve::stream::MapAlignment resolvedMapAlignment(const CarveNodeletConfig& config);

// Empty when the config is usable, else one line naming the parameter and the problem.
std::string validate(const CarveNodeletConfig& config);

}  // namespace carve_ros
