#pragma once

#include <functional>
#include <string>

#include "carve_ros/core/stream/engine_factory.h"

namespace carve::tools {

struct OfflineOptions {
  std::string dataset;
  std::string out;
  std::string engine;  // groundtruth | tiny | network; "" = groundtruth when the dataset has it
  stream::EngineSpec spec;  // weights, config, key_mapping, device, dtype, threads, corrupt
  int window = 16;
  int overlap = 4;
  double keyframe_disparity_px = 0.0;
  std::string align = "median_scale_points";
  std::string scale_mode = "none";
  double fixed_scale = 1.0;
  std::string map_alignment = "gravity";  // gravity | camera (odom needs a robot: nodelet only)
  std::string frames;                     // "A:B"
  double resolution_m = 0.05;
  double max_range_m = 4.0;
  std::string octomap;  // "" = OUT/map.bt
  bool map = true;
  bool write_depth = true;
  bool progress = true;
};

struct OfflineSummary {
  std::string text;  // what the tool prints at the end
};

// Runs dataset -> Pipeline -> outputs (files listed in offline_main.cpp). `interrupted` is
// polled between frames: when it returns true the run stops and writes what it has.
class OfflineRunner {
 public:
  explicit OfflineRunner(const OfflineOptions& options);
  OfflineSummary run(const std::function<bool()>& interrupted);

 private:
  OfflineOptions options_;
};

}  // namespace carve::tools
