#pragma once

#include <cstdint>
#include <mutex>
#include <optional>

#include <ros/ros.h>
#include <std_msgs/Header.h>

#include "carve_ros/core/mapping/incremental_map_renderer.h"
#include "carve_ros/core/mapping/octomap_mapper.h"
#include "carve_ros/ros/octomap_params.h"

namespace carve_ros {

// OctomapNodelet's outputs, octomap_server's topics: octomap_binary, octomap_full, the occupied
// voxels as markers and centres, and projected_map. The core's IncrementalMapRenderer keeps them
// up to date from the map's changes, locking the map in short slices (insertion does not wait
// for a publish); this class only converts its outputs to messages. A topic is built only when
// it has a subscriber (or is latched) and its content changed since it was last published (or a
// subscriber joined a topic that is not latched). Called from the publish timer only.
class MapPublisher {
 public:
  MapPublisher(ros::NodeHandle& nh, const OctomapNodeletConfig& config);

  // Renders what changed in the map (taking the mapper's changes: nothing else may take them)
  // and publishes. Returns the renderer's account (`rendered` false when the map had not
  // changed).
  carve::mapping::IncrementalMapRenderer::UpdateStats publish(carve::mapping::OctomapMapper& mapper,
                                                              const std_msgs::Header& header);
  // projected_map's last ground level under ~projected_map/ground auto (for diagnostics).
  std::optional<double> groundLevel() const;
  // The map's size as of the last publish, without a walk of the tree (nullopt before it).
  std::optional<carve::mapping::MapStats> stats() const;

 private:
  struct Topic {
    ros::Publisher pub;
    std::uint64_t version = 0;      // of the content last published
    std::uint32_t subscribers = 0;  // when it was last published
  };
  // Whether `topic` should be published with content `version` now.
  bool due(Topic* topic, std::uint64_t version) const;
  static carve::mapping::IncrementalMapRenderer::Config rendererConfig(
      const OctomapNodeletConfig& config);

  const OctomapNodeletConfig config_;
  carve::mapping::IncrementalMapRenderer renderer_;
  Topic binary_, full_, markers_, centers_, grid_;
  mutable std::mutex info_mutex_;
  std::optional<double> ground_z_;  // the last estimate
  std::optional<carve::mapping::MapStats> stats_;
};

}  // namespace carve_ros
