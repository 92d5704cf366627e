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
  bool full = false;            // everything may have changed (reset, rebuild swap, load)
  std::size_t num_updates = 0;  // voxel updates (free + occupied) since the last take
  Eigen::Vector3d min_W = Eigen::Vector3d::Zero();  // metric bounds of the updated voxels
  Eigen::Vector3d max_W = Eigen::Vector3d::Zero();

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
  void markAll() { full_ = true; }

  // The changes so far; clears them.
  MapChanges take();
  bool pending() const { return full_ || num_updates_ > 0 || has_box_; }

 private:
  double resolution_m_;
  bool full_ = false;
  bool has_box_ = false;
  std::size_t num_updates_ = 0;
  int min_key_[3] = {0, 0, 0};
  int max_key_[3] = {0, 0, 0};
};

}  // namespace carve::mapping
