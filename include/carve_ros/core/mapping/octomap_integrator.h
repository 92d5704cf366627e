#pragma once

#include <cstddef>
#include <limits>
#include <memory>
#include <string>
#include <vector>

#include <octomap/AbstractOccupancyOcTree.h>
#include <Eigen/Core>

#include "carve_ros/core/common/point_cloud.h"
#include "carve_ros/core/mapping/map_change_tracker.h"
#include "carve_ros/core/mapping/map_stats.h"

namespace octomap {
class OcTree;
class ColorOcTree;
}  // namespace octomap

namespace carve::mapping {

// One cloud to integrate: points in the world (map) frame and the sensor centre they were seen
// from (the camera centre, the start of every ray).
struct Scan {
  PointCloud points_W;
  Eigen::Vector3d sensor_origin_W = Eigen::Vector3d::Zero();
};

// Counters of one integrate call, for logs and diagnostics.
struct IntegrationStats {
  std::size_t points_in = 0;         // points received
  std::size_t points_used = 0;       // after the confidence / z / finite filters
  std::size_t rays = 0;              // rays cast (de-duplicated endpoints when discretising)
  std::size_t free_updates = 0;      // voxels updated as free (passed, never hit in a scan)
  std::size_t occupied_updates = 0;  // voxels updated as occupied

  IntegrationStats& operator+=(const IntegrationStats& other);
};

// Fuses point clouds into an OctoMap (OcTree, or ColorOcTree when `color` is set) by ray
// casting from the sensor centre: the endpoint's voxel is a hit, every voxel the ray crosses
// before it a miss; a voxel both hit and crossed within one scan counts as hit only; an endpoint
// beyond max range gives misses up to max range and no hit. This is OcTree::insertPointCloud's
// model (octomap_server's insertScan), made faster by:
//  - discretising: endpoints are de-duplicated per (sub-)voxel cell and one ray cast per cell,
//    to the centroid of its points (a 640x480 depth image at 5 cm has 10-20x fewer distinct
//    cells than pixels; the centroid, unlike the cell centre, stays on the observed surface, so
//    the ray does not clear voxels behind it);
//  - a branch-free 3D-DDA (same voxels as computeRayKeys) marking ray voxels in a per-scan
//    bitmap over the scan's bounding box (flat hash tables when the box is too large), instead
//    of an unordered_set insert per step;
//  - applying each scan's updates in one ordered descent of the tree (lazy: inner nodes are
//    recomputed once per integrate call, along the touched paths only);
//  - casting rays on `num_threads` std::threads (liboctomap's OpenMP path is not built in Debian).
// Not thread-safe: one caller at a time (OctomapMapper adds the locking).
class OctomapIntegrator {
 public:
  struct Config {
    double resolution_m = 0.05;
    double prob_hit = 0.7;       // octomap_server sensor_model/hit
    double prob_miss = 0.4;      // sensor_model/miss
    double clamping_min = 0.12;  // sensor_model/min
    double clamping_max = 0.97;  // sensor_model/max
    double occupancy_threshold = 0.5;
    double max_range_m = -1.0;    // sensor_model/max_range; < 0: unlimited (octomap_server default)
    float min_confidence = 0.0f;  // points below are dropped (when the cloud has confidence)
    bool color = false;           // ColorOcTree, colours averaged per voxel
    // pointcloud_min_z / pointcloud_max_z: points outside, in the world frame, are dropped.
    double pointcloud_min_z_m = -std::numeric_limits<double>::infinity();
    double pointcloud_max_z_m = std::numeric_limits<double>::infinity();
    // One ray per distinct endpoint voxel (to its points' centroid); false casts one ray per
    // point, exactly as insertPointCloud(discretize=false) (slower, for reference).
    bool discretize = true;
    // With discretize: endpoints are de-duplicated per cell of the voxel split this many times
    // per axis (1 = one ray per voxel). 2 casts ~3x more rays, but also clears the free voxels
    // at the rim of each voxel's ray cone, which brings the map to within 1% of
    // insertPointCloud's.
    int ray_subdivision = 2;
    // Batched lazy updates; false updates key by key through OcTree::updateNode(lazy=false),
    // pruning as it goes, like octomap_server (slow, for reference).
    bool lazy_eval = true;
    int num_threads = 2;

    std::string validate() const;
  };

  explicit OctomapIntegrator(const Config& config);
  ~OctomapIntegrator();
  OctomapIntegrator(const OctomapIntegrator&) = delete;
  OctomapIntegrator& operator=(const OctomapIntegrator&) = delete;

  const Config& config() const { return config_; }

  // Integrates one scan. Throws carve::Error on an inconsistent cloud.
  IntegrationStats integrate(const PointCloud& points_W, const Eigen::Vector3d& sensor_origin_W);
  // Integrates scans in order, each with its own hit/miss sets (as separate integrate calls),
  // rays cast in parallel across scans, and one inner-node update at the end.
  IntegrationStats integrateBatch(const std::vector<Scan>& scans);

  // Empties the map.
  void reset();
  // Merges identical siblings (octomap's prune): less memory, same voxels. Integration keeps
  // working on a pruned tree (pruned nodes are expanded where updates reach them).
  void prune();
  // Sets every known leaf inside the box to free at clamping_min (octomap_server's ~clear_bbx).
  void clearBoundingBox(const Eigen::Vector3d& min_W, const Eigen::Vector3d& max_W);
  // Writes .bt (binary, max-likelihood) or .ot (full probabilities); the extension decides.
  void save(const std::string& path) const;
  MapStats stats() const;

  // The map. tree() is an OcTree or a ColorOcTree (config().color); the typed accessors return
  // null for the other kind.
  const octomap::AbstractOccupancyOcTree& tree() const { return *tree_; }
  const octomap::OcTree* ocTree() const;
  const octomap::ColorOcTree* colorOcTree() const;

  // Voxels updated since the last call (see MapChanges); clears them.
  MapChanges takeChanges() { return changes_.take(); }
  bool hasChanges() const { return changes_.pending(); }

 private:
  struct Workspace;

  void applyUpdates(std::size_t first_update, std::size_t count);

  const Config config_;
  std::unique_ptr<octomap::AbstractOccupancyOcTree> tree_;
  std::unique_ptr<Workspace> workspace_;
  MapChangeTracker changes_;
};

// An empty OcTree / ColorOcTree with the config's resolution and sensor model.
std::unique_ptr<octomap::AbstractOccupancyOcTree> makeTree(const OctomapIntegrator::Config& config);

}  // namespace carve::mapping
