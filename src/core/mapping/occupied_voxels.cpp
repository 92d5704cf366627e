#include "carve_ros/core/mapping/occupied_voxels.h"

#include <type_traits>

#include "internal/tree_dispatch.h"

namespace carve::mapping {

std::size_t OccupiedVoxels::size() const {
  std::size_t n = 0;
  for (const auto& level : levels) n += level.centers_W.size();
  return n;
}

std::vector<Eigen::Vector3f> OccupiedVoxels::allCenters() const {
  std::vector<Eigen::Vector3f> out;
  out.reserve(size());
  for (const auto& level : levels)
    out.insert(out.end(), level.centers_W.begin(), level.centers_W.end());
  return out;
}

OccupiedVoxels collectOccupiedVoxels(const octomap::AbstractOccupancyOcTree& tree,
                                     const OccupiedVoxelsOptions& options) {
  OccupiedVoxels out;
  internal::visitTree(tree, [&](const auto& t) {
    using TreeT = std::remove_cv_t<std::remove_reference_t<decltype(t)>>;
    const unsigned depth = t.getTreeDepth();
    out.levels.resize(depth + 1);
    for (unsigned d = 0; d <= depth; ++d) {
      out.levels[d].depth = d;
      out.levels[d].size_m = t.getNodeSize(d);
    }
    for (auto it = t.begin_leafs(), end = t.end_leafs(); it != end; ++it) {
      if (!t.isNodeOccupied(*it)) continue;
      const double z = it.getZ();
      if (!(z > options.min_z_m && z < options.max_z_m)) continue;
      auto& level = out.levels[it.getDepth()];
      level.centers_W.emplace_back(it.getX(), it.getY(), z);
      if constexpr (std::is_same_v<TreeT, octomap::ColorOcTree>) {
        const auto c = it->getColor();
        level.colors.push_back({c.r, c.g, c.b});
      }
    }
  });
  return out;
}

}  // namespace carve::mapping
