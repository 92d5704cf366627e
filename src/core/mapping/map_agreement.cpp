#include "carve_ros/core/mapping/map_agreement.h"

#include <cmath>
#include <sstream>

#include "carve_ros/core/common/error.h"
#include "internal/tree_dispatch.h"

namespace carve::mapping {
namespace {

// Calls fn(key, occupied) for every finest-level voxel of every leaf.
template <typename Tree, typename Fn>
void forEachVoxel(const Tree& t, Fn&& fn) {
  const unsigned max_depth = t.getTreeDepth();
  for (auto it = t.begin_leafs(), end = t.end_leafs(); it != end; ++it) {
    const bool occupied = t.isNodeOccupied(*it);
    const int span = 1 << (max_depth - it.getDepth());
    const octomap::OcTreeKey base = it.getIndexKey();
    for (int dz = 0; dz < span; ++dz) {
      for (int dy = 0; dy < span; ++dy) {
        for (int dx = 0; dx < span; ++dx) {
          fn(octomap::OcTreeKey(base[0] + dx, base[1] + dy, base[2] + dz), occupied);
        }
      }
    }
  }
}

}  // namespace

std::string MapAgreement::toString() const {
  std::ostringstream out;
  out << "agreement " << fraction() * 100.0 << "% of " << known_union << " known voxels ("
      << state_differs << " differ in state, " << only_a << " known only in a, " << only_b
      << " only in b; occupied a " << occupied_a << ", b " << occupied_b << ", both "
      << occupied_agree << ")";
  return out.str();
}

MapAgreement compareMaps(const octomap::AbstractOccupancyOcTree& a,
                         const octomap::AbstractOccupancyOcTree& b) {
  if (std::abs(a.getResolution() - b.getResolution()) > 1e-12) {
    throw Error("compareMaps: resolutions differ (" + std::to_string(a.getResolution()) + " vs " +
                std::to_string(b.getResolution()) + ")");
  }
  MapAgreement result;
  internal::visitTree(a, [&](const auto& ta) {
    internal::visitTree(b, [&](const auto& tb) {
      forEachVoxel(ta, [&](const octomap::OcTreeKey& key, bool occupied) {
        ++result.known_union;
        if (occupied) ++result.occupied_a;
        const auto* node = tb.search(key);
        if (node == nullptr) {
          ++result.only_a;
          return;
        }
        const bool occupied_b = tb.isNodeOccupied(node);
        if (occupied_b == occupied) {
          ++result.agree;
          if (occupied) ++result.occupied_agree;
        } else {
          ++result.state_differs;
        }
      });
      forEachVoxel(tb, [&](const octomap::OcTreeKey& key, bool occupied) {
        if (occupied) ++result.occupied_b;
        if (ta.search(key) == nullptr) {
          ++result.only_b;
          ++result.known_union;
        }
      });
    });
  });
  return result;
}

}  // namespace carve::mapping
