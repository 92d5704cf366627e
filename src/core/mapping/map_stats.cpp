#include "carve_ros/core/mapping/map_stats.h"

#include <sstream>

#include "internal/tree_dispatch.h"

namespace carve::mapping {

std::string MapStats::toString() const {
  std::ostringstream out;
  out << "resolution " << resolution_m << " m, " << num_nodes << " nodes (" << num_leaf_nodes
      << " leaves), " << known_voxels << " known voxels (" << occupied_voxels << " occupied, "
      << free_voxels << " free), " << memory_bytes << " bytes";
  return out.str();
}

MapStats computeMapStats(const octomap::AbstractOccupancyOcTree& tree) {
  MapStats stats;
  stats.resolution_m = tree.getResolution();
  stats.num_nodes = tree.size();
  stats.memory_bytes = tree.memoryUsage();
  internal::visitTree(tree, [&](const auto& t) {
    const unsigned max_depth = t.getTreeDepth();
    for (auto it = t.begin_leafs(), end = t.end_leafs(); it != end; ++it) {
      const std::size_t voxels = std::size_t{1} << (3 * (max_depth - it.getDepth()));
      ++stats.num_leaf_nodes;
      stats.known_voxels += voxels;
      if (t.isNodeOccupied(*it)) {
        stats.occupied_voxels += voxels;
      } else {
        stats.free_voxels += voxels;
      }
    }
  });
  return stats;
}

}  // namespace carve::mapping
