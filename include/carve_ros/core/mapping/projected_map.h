#pragma once

#include <cstdint>
#include <limits>
#include <optional>
#include <vector>

#include <octomap/AbstractOccupancyOcTree.h>
#include <Eigen/Core>

#include "carve_ros/core/mapping/map_change_tracker.h"

namespace carve::mapping {

// A 2D occupancy grid laid out as nav_msgs/OccupancyGrid: row-major, row = y, cell (0,0)'s
// corner at origin_W, values 0 free, 100 occupied, -1 unknown.
struct OccupancyGrid2D {
  static constexpr std::int8_t kFree = 0;
  static constexpr std::int8_t kOccupied = 100;
  static constexpr std::int8_t kUnknown = -1;

  double resolution_m = 0.0;
  Eigen::Vector2d origin_W = Eigen::Vector2d::Zero();
  int width = 0;
  int height = 0;
  std::vector<std::int8_t> data;

  bool empty() const { return data.empty(); }
  std::int8_t at(int x, int y) const { return data[static_cast<std::size_t>(y) * width + x]; }
  // The value of the cell holding (x, y) metres, kUnknown outside the grid.
  std::int8_t valueAt(double x_m, double y_m) const;

  // Grid extent in octree keys (internal bookkeeping for incremental updates).
  int min_key_x = 0;
  int min_key_y = 0;

  // Sizes the grid to span octree keys [min_x, max_x] x [min_y, max_y], every cell unknown
  // (resolution_m must be set).
  void fitToKeys(int min_x, int min_y, int max_x, int max_y);
};

// Which leaves project: those reaching into octomap_server's (occupancy_min_z, occupancy_max_z)
// and, when the ground level is known, into (ground + min_height, ground + max_height), so the
// floor itself is no obstacle and a ceiling none either.
struct ProjectionConfig {
  double occupancy_min_z_m = -std::numeric_limits<double>::infinity();
  double occupancy_max_z_m = std::numeric_limits<double>::infinity();
  std::optional<double> ground_z_m;
  double min_height_m = 0.1;
  double max_height_m = 2.0;

  double minZ() const;  // the band both limits leave
  double maxZ() const;
};

// Projects the map down like octomap_server's projected_map: a column with any occupied leaf in
// the z range is occupied, else free if it has a free leaf there, else unknown. The grid covers
// the x/y extent of all known leaves at the finest resolution.
OccupancyGrid2D projectMap(const octomap::AbstractOccupancyOcTree& tree,
                           const ProjectionConfig& config = {});

// Refreshes only the columns under `changes`; recomputes everything when the changes are
// `full` or reach outside the grid. Returns true when the update was local.
bool updateProjectedMap(const octomap::AbstractOccupancyOcTree& tree,
                        const ProjectionConfig& config, const MapChanges& changes,
                        OccupancyGrid2D* grid);

}  // namespace carve::mapping
