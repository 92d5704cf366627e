#pragma once

#include <string>
#include <utility>
#include <vector>

#include <ros/node_handle.h>

#include "carve_ros/core/mapping/ground_level.h"
#include "carve_ros/core/mapping/octomap_mapper.h"
#include "carve_ros/core/mapping/projected_map.h"
#include "carve_ros/ros/param_table.h"

namespace carve_ros {

// What OctomapNodelet does when CarveNodelet defines its map frame anew (Window.map_reset: a
// ~reset, a time jump back such as a bag loop, an image size change).
enum class OnReset {
  kClear,  // start an empty map: the old one is in a frame that no longer exists
  kKeep,   // keep fusing into the same map (the new chain's frame is laid over the old one)
};
const std::vector<std::pair<std::string, OnReset>>& onResetNames();  // {"clear", "keep"}

// OctomapNodelet's private parameters; octomap_server's names where they mean the same thing.
struct OctomapNodeletConfig {
  std::string frame_id = "map";   // the map frame (octomap_server: frame_id)
  bool latch = false;             // latch the map topics (octomap_server: latch)
  double publish_period_s = 1.0;  // map topics are published at most this often, and only on change
  double tf_timeout_s = 0.5;      // how long a cloud waits for map -> camera
  // A cloud is integrated integration_delay_s after the `window` message of its window, and at
  // most integration_hold_s after its transform arrived; hold 0 = at once. See IntegrationGate.
  double integration_hold_s = 1.0;
  double integration_delay_s = 0.1;
  int point_stride = 2;              // use every N-th pixel of the organised input cloud
  int queue_size = 8;                // clouds waiting for integration (oldest dropped beyond)
  int worker_nice = 0;               // CPU priority of integration and rebuilds (0 normal .. 19)
  std::string save_path = "map.bt";  // ~save_map with an empty path writes here
  OnReset on_reset = OnReset::kClear;
  double prune_period_s = 30.0;  // octomap's prune (same voxels, less memory) this often
  // Byte budget of the keyframe clouds kept for re-posing (0 = unbounded). 256 MB keep about
  // 1.5 h of keyframes at 2 per second; beyond it the oldest are thinned, then dropped (they
  // stay in the map, they just can no longer be moved by a correction).
  double store_max_mb = 256.0;
  carve::mapping::OctomapMapper::Config mapper;
  carve::mapping::ProjectionConfig projection;  // ground_z_m is set at run time (see ground)
  carve::mapping::GroundReference projected_ground = carve::mapping::GroundReference::kAuto;

  OctomapNodeletConfig() {
    mapper.integrator.max_range_m = 5.0;  // a monocular depth map is unreliable far away
  }
};

const std::vector<ParamEntry<OctomapNodeletConfig>>& octomapNodeletParams();
// Reads every entry of the table from pnh (defaults where unset). An invalid enum name is
// reported in *error (the first one); the rest of the config is still read.
OctomapNodeletConfig loadOctomapNodeletConfig(const ros::NodeHandle& pnh, std::string* error);
std::string validate(const OctomapNodeletConfig& config);

}  // namespace carve_ros
