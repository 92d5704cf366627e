#pragma once

#include <mutex>
#include <optional>

#include <ros/ros.h>
#include <std_msgs/Header.h>

#include "carve_ros/core/mapping/octomap_mapper.h"
#include "carve_ros/core/mapping/projected_map.h"
#include "carve_ros/ros/octomap_params.h"

namespace carve_ros {

// OctomapNodelet's outputs, octomap_server's topics: octomap_binary, octomap_full, the occupied
// voxels as markers and centres, and projected_map (kept between calls and updated where the
// map changed). Only topics with a subscriber (or latched ones) are built. Called from the
// publish timer only.
class MapPublisher {
 public:
  MapPublisher(ros::NodeHandle& nh, const OctomapNodeletConfig& config);

  // Renders the map under its lock; `changes` as taken from the mapper since the last call.
  void publish(const carve::mapping::OctomapMapper& mapper,
               const carve::mapping::MapChanges& changes, const std_msgs::Header& header);
  // projected_map's last ground level under ~projected_map/ground auto (for diagnostics).
  std::optional<double> groundLevel() const;

 private:
  std::optional<double> findGround(const octomap::AbstractOccupancyOcTree& tree);

  const OctomapNodeletConfig config_;
  ros::Publisher binary_pub_, full_pub_, markers_pub_, centers_pub_, grid_pub_;
  carve::mapping::OccupancyGrid2D grid_;
  std::optional<double> grid_ground_z_;  // the ground level grid_ was projected with
  mutable std::mutex ground_mutex_;
  std::optional<double> ground_z_;  // the last estimate
};

}  // namespace carve_ros
