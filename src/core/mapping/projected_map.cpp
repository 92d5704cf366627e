#include "carve_ros/core/mapping/projected_map.h"

#include <algorithm>
#include <cmath>

#include "internal/tree_dispatch.h"

namespace carve::mapping {
namespace {

constexpr int kTreeMaxVal = 32768;

// Paints leaves of `t` (those from `begin` to `end`) into the grid, clipped to key columns
// [x0, x1] x [y0, y1].
template <typename Tree, typename It>
void paintLeaves(const Tree& t, It begin, It end, const ProjectionConfig& config, int x0, int x1,
                 int y0, int y1, OccupancyGrid2D* grid) {
  const unsigned max_depth = t.getTreeDepth();
  const double min_z = config.minZ(), max_z = config.maxZ();
  for (auto it = begin; it != end; ++it) {
    const double z = it.getZ();
    const double half = 0.5 * it.getSize();
    if (!(z + half > min_z && z - half < max_z)) continue;
    const bool occupied = t.isNodeOccupied(*it);
    const int span = 1 << (max_depth - it.getDepth());
    const octomap::OcTreeKey key = it.getIndexKey();
    const int kx0 = std::max<int>(key[0], x0), kx1 = std::min<int>(key[0] + span - 1, x1);
    const int ky0 = std::max<int>(key[1], y0), ky1 = std::min<int>(key[1] + span - 1, y1);
    for (int ky = ky0; ky <= ky1; ++ky) {
      std::int8_t* row =
          grid->data.data() + static_cast<std::size_t>(ky - grid->min_key_y) * grid->width;
      for (int kx = kx0; kx <= kx1; ++kx) {
        std::int8_t& cell = row[kx - grid->min_key_x];
        if (occupied) {
          cell = OccupancyGrid2D::kOccupied;
        } else if (cell == OccupancyGrid2D::kUnknown) {
          cell = OccupancyGrid2D::kFree;
        }
      }
    }
  }
}

}  // namespace

double ProjectionConfig::minZ() const {
  return ground_z_m ? std::max(occupancy_min_z_m, *ground_z_m + min_height_m) : occupancy_min_z_m;
}

double ProjectionConfig::maxZ() const {
  return ground_z_m ? std::min(occupancy_max_z_m, *ground_z_m + max_height_m) : occupancy_max_z_m;
}

void OccupancyGrid2D::fitToKeys(int min_x, int min_y, int max_x, int max_y) {
  min_key_x = min_x;
  min_key_y = min_y;
  width = max_x - min_x + 1;
  height = max_y - min_y + 1;
  origin_W =
      Eigen::Vector2d((min_x - kTreeMaxVal) * resolution_m, (min_y - kTreeMaxVal) * resolution_m);
  data.assign(static_cast<std::size_t>(width) * height, kUnknown);
}

std::int8_t OccupancyGrid2D::valueAt(double x_m, double y_m) const {
  const int x = static_cast<int>(std::floor((x_m - origin_W.x()) / resolution_m));
  const int y = static_cast<int>(std::floor((y_m - origin_W.y()) / resolution_m));
  if (x < 0 || y < 0 || x >= width || y >= height) return kUnknown;
  return at(x, y);
}

OccupancyGrid2D projectMap(const octomap::AbstractOccupancyOcTree& tree,
                           const ProjectionConfig& config) {
  OccupancyGrid2D grid;
  grid.resolution_m = tree.getResolution();
  internal::visitTree(tree, [&](const auto& t) {
    const unsigned max_depth = t.getTreeDepth();
    int min_x = std::numeric_limits<int>::max(), min_y = min_x;
    int max_x = std::numeric_limits<int>::min(), max_y = max_x;
    for (auto it = t.begin_leafs(), end = t.end_leafs(); it != end; ++it) {
      const int span = 1 << (max_depth - it.getDepth());
      const octomap::OcTreeKey key = it.getIndexKey();
      min_x = std::min<int>(min_x, key[0]);
      min_y = std::min<int>(min_y, key[1]);
      max_x = std::max<int>(max_x, key[0] + span - 1);
      max_y = std::max<int>(max_y, key[1] + span - 1);
    }
    if (max_x < min_x) return;  // empty map
    grid.fitToKeys(min_x, min_y, max_x, max_y);
    paintLeaves(t, t.begin_leafs(), t.end_leafs(), config, min_x, max_x, min_y, max_y, &grid);
  });
  return grid;
}

bool updateProjectedMap(const octomap::AbstractOccupancyOcTree& tree,
                        const ProjectionConfig& config, const MapChanges& changes,
                        OccupancyGrid2D* grid) {
  if (!changes.any()) return true;
  const double res = tree.getResolution();
  const int x0 = static_cast<int>(std::floor(changes.min_W.x() / res)) + kTreeMaxVal;
  const int y0 = static_cast<int>(std::floor(changes.min_W.y() / res)) + kTreeMaxVal;
  const int x1 = static_cast<int>(std::ceil(changes.max_W.x() / res)) + kTreeMaxVal - 1;
  const int y1 = static_cast<int>(std::ceil(changes.max_W.y() / res)) + kTreeMaxVal - 1;
  const bool inside = !grid->empty() && grid->resolution_m == res && x0 >= grid->min_key_x &&
                      y0 >= grid->min_key_y && x1 < grid->min_key_x + grid->width &&
                      y1 < grid->min_key_y + grid->height;
  if (changes.full || !inside) {
    *grid = projectMap(tree, config);
    return false;
  }
  for (int ky = y0; ky <= y1; ++ky) {
    std::fill_n(grid->data.begin() + static_cast<std::size_t>(ky - grid->min_key_y) * grid->width +
                    (x0 - grid->min_key_x),
                x1 - x0 + 1, OccupancyGrid2D::kUnknown);
  }
  internal::visitTree(tree, [&](const auto& t) {
    const octomap::OcTreeKey lo(x0, y0, 0), hi(x1, y1, 2 * kTreeMaxVal - 1);
    paintLeaves(t, t.begin_leafs_bbx(lo, hi), t.end_leafs_bbx(), config, x0, x1, y0, y1, grid);
  });
  return true;
}

}  // namespace carve::mapping
