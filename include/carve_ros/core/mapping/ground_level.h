#pragma once

#include <optional>
#include <string>
#include <utility>
#include <vector>

#include <octomap/AbstractOccupancyOcTree.h>

namespace carve::mapping {

// Where projected_map's ground level comes from.
enum class GroundReference {
  kAuto,  // estimateGroundLevel on the map
  kZero,  // map z = 0 (a map anchored to a robot's odom)
  kNone,  // no ground: only octomap_server's occupancy_min_z / occupancy_max_z apply
};
// {"auto", "zero", "none"}.
const std::vector<std::pair<std::string, GroundReference>>& groundReferenceNames();

struct GroundLevelOptions {
  double min_fraction = 0.2;  // a ground layer holds at least this share of the fullest layer
  int min_cells = 50;         // ... and at least this many occupied cells (finest resolution)
};

// Height (map z, metres) of the ground in a gravity-aligned map (z up): the lowest horizontal
// layer of occupied cells that is a substantial surface rather than stray points below the
// floor, taken at its fullest cell layer (a noisy floor spans two or three). nullopt when no
// layer qualifies (an empty map, or no floor seen yet). Throws for unsupported tree types.
std::optional<double> estimateGroundLevel(const octomap::AbstractOccupancyOcTree& tree,
                                          const GroundLevelOptions& options = {});

// The same estimate from the occupied area per layer: (z key, area in finest cells) pairs with
// area > 0, ascending z key (what estimateGroundLevel gathers from the tree; an incremental
// renderer keeps it up to date instead).
std::optional<double> estimateGroundLevelFromLayers(
    const std::vector<std::pair<int, double>>& layer_areas, double resolution_m,
    const GroundLevelOptions& options = {});

}  // namespace carve::mapping
