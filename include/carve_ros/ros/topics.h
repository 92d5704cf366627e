#pragma once

// Topic names, relative to the nodelet's public namespace (remap them in launch files).
namespace carve_ros::topics {

// CarveNodelet inputs.
constexpr char kImage[] = "image";
constexpr char kCameraInfo[] = "camera_info";    // optional: calibrated intrinsics to compare with
constexpr char kMetricDepth[] = "metric_depth";  // optional: scale_mode depth / groundtruth engine

// CarveNodelet outputs.
constexpr char kDepth[] = "depth";
constexpr char kDepthConfidence[] = "depth/confidence";
constexpr char kDepthCameraInfo[] = "depth/camera_info";
constexpr char kPoints[] = "points";
constexpr char kPose[] = "pose";
constexpr char kPath[] = "path";
constexpr char kWindow[] = "window";
constexpr char kMapCorrection[] = "map_correction";  // loop closures and re-levelling

}  // namespace carve_ros::topics
