#pragma once

#include <string>
#include <vector>

#include <ros/node_handle.h>

#include "carve_ros/ros/param_table.h"

namespace carve_ros {

// Everything CarveNodelet reads from its private namespace (config/carve.yaml documents each).
struct CarveNodeletConfig {
  // Frames (REP 103/105).
  std::string map_frame = "map";
  std::string camera_frame;  // empty: the image's header.frame_id, else "carve_camera_optical"
  std::string odom_frame;    // set with base_frame to publish map->odom through the robot's TF
  std::string base_frame;
  bool publish_tf = true;

  // Engine.
  std::string engine = "network";  // network | groundtruth
  std::string weights;             // model.safetensors (VGGT-1B or CARVE)
  std::string config;              // config.json; empty = VGGT-1B defaults
  std::string key_mapping;         // optional JSON key mapping for a released CARVE checkpoint
  std::string device = "cpu";      // cpu | cuda
  std::string dtype = "fp32";      // fp32 | bf16 | fp16 (fp16 needs cuda)
  int threads = 0;                 // 0 = all cores

  // Scheduling.
  int queue_size = 4;              // drop-oldest queue between the callback and the engine
  double image_timeout_s = 5.0;    // diagnostics warn when no image arrived for this long
};

const std::vector<ParamEntry<CarveNodeletConfig>>& carveNodeletParams();

// Reads every entry of the table from pnh; returns the config (defaults where unset).
CarveNodeletConfig loadCarveNodeletConfig(const ros::NodeHandle& pnh);

// Empty when the config is usable, else one line naming the parameter and the problem.
std::string validate(const CarveNodeletConfig& config);

}  // namespace carve_ros
