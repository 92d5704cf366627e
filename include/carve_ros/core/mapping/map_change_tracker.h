#pragma once

#include <cstddef>
#include <cstdint>
#include <vector>  // before OcTreeKey.h, which uses std::vector without it

#include <octomap/OcTreeKey.h>
#include <Eigen/Core>

namespace carve::mapping {

// What changed in a map since the last publish: a box around the updated voxels (so renderings
// such as the projected grid can be refreshed locally) and how many voxel updates fell in it.
struct MapChanges {
  // Tree depth of the blocks `blocks` names: a block is a depth-12 node, 16^3 voxels.
  static constexpr unsigned kBlockDepth = 12;
  static constexpr unsigned kBlockShift = 3 * (16 - kBlockDepth);  // Morton code -> block code

  bool full = false;            // everything may have changed (reset, rebuild swap, load)
  std::size_t num_updates = 0;  // voxel updates (free + occupied) since the last take
  Eigen::Vector3d min_W = Eigen::Vector3d::Zero();  // metric bounds of the updated voxels
  Eigen::Vector3d max_W = Eigen::Vector3d::Zero();
  // Blocks holding a leaf whose value (log-odds, colour) or existence changed, as Morton codes
  // of the voxel code >> kBlockShift (so their order is the tree's depth-first order); sorted,
  // distinct. Finer than the box: re-updating a voxel clamped in the update's direction (most of
  // the free space a scan crosses again) changes nothing and is not listed.
  std::vector<std::uint64_t> blocks;
  // The tree's shape changed without any voxel changing (prune): renderings of the tree's nodes
  // (serialisations) are stale, voxel renderings are not. Not counted by any().
  bool restructured = false;

  bool any() const { return full || num_updates > 0; }
};

// Accumulates updated voxel keys as a bounding box in key space; cheap enough to call on every
// integrated cloud. Not thread-safe: its owner (the integrator) serialises access.
class MapChangeTracker {
 public:
  explicit MapChangeTracker(double resolution_m) : resolution_m_(resolution_m) {}

  void addKeyBox(const octomap::OcTreeKey& min_key, const octomap::OcTreeKey& max_key,
                 std::size_t num_updates);
  void addMetricBox(const Eigen::Vector3d& min_W, const Eigen::Vector3d& max_W);
  // Block codes (MapChanges::blocks) of changed leaves, any order, repeats allowed.
  void addBlocks(const std::uint64_t* block_codes, std::size_t n);
  void markAll() { full_ = true; }
  void markRestructured() { restructured_ = true; }

  // The changes so far; clears them.
  MapChanges take();
  // Whether a voxel changed (a restructuring alone is no reason to republish: it waits, in
  // take(), for the next change).
  bool pending() const { return full_ || num_updates_ > 0 || has_box_ || !blocks_.empty(); }

 private:
  double resolution_m_;
  bool full_ = false;
  bool restructured_ = false;
  std::vector<std::uint64_t> blocks_;
  bool has_box_ = false;
  std::size_t num_updates_ = 0;
  int min_key_[3] = {0, 0, 0};
  int max_key_[3] = {0, 0, 0};
};

}  // namespace carve::mapping
