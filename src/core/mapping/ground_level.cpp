#include "carve_ros/core/mapping/ground_level.h"

#include <algorithm>
#include <map>

#include "internal/tree_dispatch.h"

namespace carve::mapping {
namespace {
constexpr int kTreeCentreKey = 32768;  // octomap's key of coordinate 0 (16-level trees)
}  // namespace

const std::vector<std::pair<std::string, GroundReference>>& groundReferenceNames() {
  static const std::vector<std::pair<std::string, GroundReference>> kNames = {
      {"auto", GroundReference::kAuto},
      {"zero", GroundReference::kZero},
      {"none", GroundReference::kNone}};
  return kNames;
}

std::optional<double> estimateGroundLevel(const octomap::AbstractOccupancyOcTree& tree,
                                          const GroundLevelOptions& options) {
  // Occupied area per layer of finest-resolution cells, keyed by the z key.
  std::map<int, double> area;
  internal::visitTree(tree, [&](const auto& t) {
    const unsigned max_depth = t.getTreeDepth();
    for (auto it = t.begin_leafs(), end = t.end_leafs(); it != end; ++it) {
      if (!t.isNodeOccupied(*it)) continue;
      const int span = 1 << (max_depth - it.getDepth());
      const int z0 = it.getIndexKey()[2];
      for (int z = z0; z < z0 + span; ++z) area[z] += static_cast<double>(span) * span;
    }
  });
  return estimateGroundLevelFromLayers(
      std::vector<std::pair<int, double>>(area.begin(), area.end()), tree.getResolution(), options);
}

std::optional<double> estimateGroundLevelFromLayers(const std::vector<std::pair<int, double>>& area,
                                                    double resolution_m,
                                                    const GroundLevelOptions& options) {
  if (area.empty()) return std::nullopt;
  double fullest = 0.0;
  for (const auto& [z, a] : area) fullest = std::max(fullest, a);
  const double needed = std::max<double>(options.min_cells, options.min_fraction * fullest);
  for (auto it = area.begin(); it != area.end(); ++it) {
    if (it->second < needed) continue;
    // Climb to the fullest of the adjacent layers: the floor's own height, not its underside.
    auto next = std::next(it);
    while (next != area.end() && next->first == it->first + 1 && next->second > it->second) {
      it = next++;
    }
    return (it->first - kTreeCentreKey + 0.5) * resolution_m;  // the layer's centre
  }
  return std::nullopt;
}

}  // namespace carve::mapping
