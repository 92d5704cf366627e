#pragma once

#include <cstddef>
#include <cstdint>
#include <memory>
#include <optional>
#include <string>

#include <octomap/AbstractOccupancyOcTree.h>

#include "carve_ros/core/mapping/ground_level.h"
#include "carve_ros/core/mapping/map_change_tracker.h"
#include "carve_ros/core/mapping/map_serialization.h"
#include "carve_ros/core/mapping/map_stats.h"
#include "carve_ros/core/mapping/occupied_voxels.h"
#include "carve_ros/core/mapping/projected_map.h"

namespace carve::mapping {

class OctomapMapper;

// What one publish cycle of octomap_server produces, as of one instant of the map: each output
// equals its full rendering of the tree at that instant (serializeBinary, serializeFull,
// collectOccupiedVoxels, projectMap with the estimated ground, computeMapStats).
struct MapRendering {
  std::shared_ptr<const OctomapMessageData> binary;
  std::shared_ptr<const OctomapMessageData> full;
  std::shared_ptr<const OccupiedVoxels> occupied;
  std::shared_ptr<const OccupancyGrid2D> grid;
  std::optional<double> ground_z_m;  // the ground the grid was projected with
  MapStats stats;
  // Bumped each time that output's content changes (1 = the first rendering, 0 = none yet), so a
  // publisher rebuilds a message only when its version moved.
  std::uint64_t binary_version = 0;
  std::uint64_t full_version = 0;
  std::uint64_t occupied_version = 0;
  std::uint64_t grid_version = 0;
};

// Keeps a MapRendering up to date from the map's changes instead of walking the whole tree on
// every publish. The tree is cut into blocks (depth MapChanges::kBlockDepth nodes, 16^3 voxels);
// each block's serialisations (binary, full), occupied centres, occupied area per layer (for the
// ground level), projection masks and counts are cached, and only blocks in
// MapChanges::blocks (voxels whose value changed) are rendered again; `full` and `restructured`
// changes render every block again. The nodes above the blocks (a few per block) are walked on
// every update. Assembling the outputs is then a copy of the cached pieces in the tree's order,
// without the map.
//
// With an OctomapMapper the map is locked in slices of about `slice_s` of rendering, with the
// writers waiting for the lock let in between (insertions never wait much longer than one
// slice); an output is only assembled once a slice ends with no block left to render, so it is
// always a consistent instant of the map. Not thread-safe: one caller (the publish timer).
class IncrementalMapRenderer {
 public:
  struct Config {
    OccupiedVoxelsOptions occupied;  // octomap_server's occupancy_min_z / max_z for the centres
    ProjectionConfig projection;     // its ground_z_m is ignored: `ground` decides it
    GroundReference ground = GroundReference::kAuto;
    GroundLevelOptions ground_options;
    double slice_s = 0.002;  // rendering per map lock (update(OctomapMapper&))
    int max_slices = 500;    // after that many, the rest in one lock hold: every update ends
    std::string validate() const;
  };

  // What an update did (for benchmarks and diagnostics).
  struct UpdateStats {
    bool rendered = false;  // the map had changed: the rendering is of the current map
    bool changed = false;   // some output got a new version
    int slices = 0;         // map lock holds
    std::size_t blocks_rendered = 0;
    std::size_t blocks = 0;        // blocks in the map
    double longest_slice_s = 0.0;  // longest map lock hold
    double locked_s = 0.0;         // all lock holds together
    double assemble_s = 0.0;       // building the outputs (without the lock)
  };

  explicit IncrementalMapRenderer(const Config& config);
  ~IncrementalMapRenderer();
  IncrementalMapRenderer(const IncrementalMapRenderer&) = delete;
  IncrementalMapRenderer& operator=(const IncrementalMapRenderer&) = delete;

  const Config& config() const { return config_; }

  // Brings the rendering up to the mapper's current map, taking its changes (the caller must not
  // take them elsewhere: they are what tells the renderer which blocks to render).
  UpdateStats update(OctomapMapper& mapper);
  // The same for a tree the caller owns, in one go; `changes` as taken from its integrator since
  // the previous call (or full = true).
  UpdateStats update(const octomap::AbstractOccupancyOcTree& tree, const MapChanges& changes);
  // Renders every block again at the next update.
  void invalidate();

  const MapRendering& rendering() const { return rendering_; }

 private:
  struct State;

  const Config config_;
  std::unique_ptr<State> state_;
  MapRendering rendering_;
};

}  // namespace carve::mapping
