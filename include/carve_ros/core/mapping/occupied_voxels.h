#pragma once

#include <cstddef>
#include <limits>
#include <vector>

#include <octomap/AbstractOccupancyOcTree.h>
#include <Eigen/Core>

#include "carve_ros/core/common/point_cloud.h"

namespace carve::mapping {

// Occupied leaves grouped by tree depth, what octomap_server's occupied_cells_vis_array shows
// (one CUBE_LIST marker per depth, cube size = the depth's node size) and, flattened, what
// octomap_point_cloud_centers publishes.
struct OccupiedVoxels {
  struct Level {
    unsigned depth = 0;
    double size_m = 0.0;  // edge length of a node at this depth
    std::vector<Eigen::Vector3f> centers_W;
    std::vector<Rgb> colors;  // ColorOcTree only, parallel to centers_W
  };
  std::vector<Level> levels;  // levels[d].depth == d, d = 0 .. tree depth

  std::size_t size() const;
  std::vector<Eigen::Vector3f> allCenters() const;
};

struct OccupiedVoxelsOptions {
  // octomap_server's occupancy_min_z / occupancy_max_z: leaves whose centre is outside are left
  // out.
  double min_z_m = -std::numeric_limits<double>::infinity();
  double max_z_m = std::numeric_limits<double>::infinity();
};

// Throws carve::Error for tree types other than OcTree / ColorOcTree.
OccupiedVoxels collectOccupiedVoxels(const octomap::AbstractOccupancyOcTree& tree,
                                     const OccupiedVoxelsOptions& options = {});

}  // namespace carve::mapping
