#pragma once

#include <array>
#include <cstddef>
#include <cstdint>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include <Eigen/Geometry>

#include "carve_ros/core/mapping/point_cloud.h"

namespace carve::mapping {

using KeyframeId = std::int64_t;

// A keyframe's cloud in its camera frame, compact: int16 coordinates times a per-cloud step
// (1 mm for clouds within ±32 m), optional colours. 6 bytes a point (9 with colour) instead of
// the 12-16 of a float cloud. Immutable once built, shared between the store and a rebuild.
struct CompressedCloud {
  float step_m = 0.001f;
  std::vector<std::array<std::int16_t, 3>> xyz;
  std::vector<Rgb> colors;  // empty or one per point

  std::size_t size() const { return xyz.size(); }
  std::size_t memoryBytes() const;
  PointCloud decode() const;
};

// Keeps every keyframe's cloud (camera frame) with its pose T_W_C, so the map can be rebuilt
// when poses change. Bounded: clouds are voxel-decimated on the way in (one centroid per
// voxel of the world grid, at the pose given then), and when `max_total_points` is exceeded every
// stored cloud is thinned by half, so old and new parts of the map degrade evenly. Not thread-safe.
class KeyframeCloudStore {
 public:
  struct Config {
    // Decimation voxel, best resolution / 2^k (it then nests in the map's voxels); 0 keeps all.
    double voxel_size_m = 0.025;
    std::size_t max_total_points = 0;  // 0 = unbounded
    double min_step_m = 0.001;         // finest quantisation step
    bool keep_colors = true;
    std::string validate() const;
  };

  struct Entry {
    KeyframeId id = 0;
    Eigen::Isometry3d T_W_C = Eigen::Isometry3d::Identity();
    std::shared_ptr<const CompressedCloud> cloud_C;
  };

  explicit KeyframeCloudStore(const Config& config);

  // Compresses and stores the cloud; throws carve::Error if the id is already stored.
  const Entry& add(KeyframeId id, const PointCloud& cloud_C, const Eigen::Isometry3d& T_W_C);
  // The same with a cloud already compressed by compress().
  const Entry& addCompressed(KeyframeId id, std::shared_ptr<const CompressedCloud> cloud_C,
                             const Eigen::Isometry3d& T_W_C);
  // Throws carve::Error naming the id when it is not stored.
  void setPose(KeyframeId id, const Eigen::Isometry3d& T_W_C);
  bool contains(KeyframeId id) const { return entries_.count(id) > 0; }
  const Entry& get(KeyframeId id) const;  // throws carve::Error when absent
  void clear();

  // All entries in insertion order (cheap: clouds are shared, not copied).
  std::vector<Entry> snapshot() const;

  std::size_t size() const { return entries_.size(); }
  std::size_t totalPoints() const { return total_points_; }
  std::size_t memoryBytes() const;
  std::size_t numThinnings() const { return thinnings_; }

  // The decimation + quantisation add() applies (exposed for tests and benchmarks). The
  // decimation grid is the world's, at the keyframe's pose when it is added.
  std::shared_ptr<const CompressedCloud> compress(const PointCloud& cloud_C,
                                                  const Eigen::Isometry3d& T_W_C) const;

 private:
  void thinAll();

  const Config config_;
  std::map<KeyframeId, Entry> entries_;
  std::vector<KeyframeId> order_;
  std::size_t total_points_ = 0;
  std::size_t thinnings_ = 0;
};

}  // namespace carve::mapping
