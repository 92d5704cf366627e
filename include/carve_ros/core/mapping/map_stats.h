#pragma once

#include <cstddef>
#include <string>

#include <octomap/AbstractOccupancyOcTree.h>

namespace carve::mapping {

// Size of a map. Voxels are counted at the finest level: a pruned leaf of depth d counts as
// 8^(16-d) voxels, so the counts do not depend on how much the tree happens to be pruned.
struct MapStats {
  double resolution_m = 0.0;
  std::size_t num_nodes = 0;  // all tree nodes, inner included
  std::size_t num_leaf_nodes = 0;
  std::size_t known_voxels = 0;  // occupied + free
  std::size_t occupied_voxels = 0;
  std::size_t free_voxels = 0;
  std::size_t memory_bytes = 0;  // octomap's memoryUsage() of the tree

  double bytesPerKnownVoxel() const {
    return known_voxels == 0 ? 0.0 : static_cast<double>(memory_bytes) / known_voxels;
  }
  std::string toString() const;
};

// Walks every leaf of an OcTree or ColorOcTree (throws carve::Error for other tree types).
MapStats computeMapStats(const octomap::AbstractOccupancyOcTree& tree);

}  // namespace carve::mapping
