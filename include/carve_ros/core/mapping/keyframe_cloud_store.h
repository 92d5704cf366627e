#pragma once

#include <array>
#include <cstddef>
#include <cstdint>
#include <deque>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include <Eigen/Geometry>

#include "carve_ros/core/common/point_cloud.h"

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

// What a store holds, for diagnostics.
struct KeyframeStoreStats {
  std::size_t entries = 0;
  std::size_t points = 0;
  std::size_t bytes = 0;        // memoryBytes()
  std::size_t max_bytes = 0;    // the budget; 0 = unbounded
  std::uint64_t dropped = 0;    // entries dropped for the budget (oldest first)
  std::uint64_t thinnings = 0;  // halvings (max_total_points: all clouds; max_bytes: those
                                // above the thinning floor)
};

// Keeps every keyframe's cloud (camera frame) with its pose T_W_C, so the map can be rebuilt
// when poses change. Bounded: clouds are voxel-decimated on the way in (one centroid per voxel
// of the world grid, at the pose given then); when `max_total_points` is exceeded every stored
// cloud is thinned by half, so old and new parts of the map degrade evenly. With `max_bytes`,
// memory is bounded by construction: over the budget, every cloud not yet halved
// `max_thin_levels` times is halved; once all are at that floor, the OLDEST entries are dropped
// (a dropped keyframe stays wherever its cloud was integrated; it can no longer be re-posed). The
// entry just added is never dropped, so the bound is max(max_bytes, that one entry). Each add
// costs at most max_thin_levels halvings plus one drop per entry removed. Not thread-safe.
class KeyframeCloudStore {
 public:
  struct Config {
    // Decimation voxel, best resolution / 2^k (it then nests in the map's voxels); 0 keeps all.
    double voxel_size_m = 0.025;
    std::size_t max_total_points = 0;  // 0 = unbounded
    // Byte budget of the store (memoryBytes()); 0 = unbounded. See the class comment.
    std::size_t max_bytes = 0;
    // How often max_bytes may halve a cloud before the oldest entries are dropped instead. At
    // voxel_size_m = resolution / 2 a surface map voxel holds ~4 stored centroids, so 2 halvings
    // still leave about one per voxel: a rebuild still fills the surface.
    int max_thin_levels = 2;
    double min_step_m = 0.001;  // finest quantisation step
    bool keep_colors = true;
    std::string validate() const;
  };

  struct Entry {
    KeyframeId id = 0;
    Eigen::Isometry3d T_W_C = Eigen::Isometry3d::Identity();
    std::shared_ptr<const CompressedCloud> cloud_C;
    int thin_level = 0;  // times this cloud was halved
  };

  explicit KeyframeCloudStore(const Config& config);

  // Compresses and stores the cloud; throws carve::Error if the id is already stored. The ids
  // of entries dropped for max_bytes are appended to `dropped` when given.
  const Entry& add(KeyframeId id, const PointCloud& cloud_C, const Eigen::Isometry3d& T_W_C,
                   std::vector<KeyframeId>* dropped = nullptr);
  // The same with a cloud already compressed by compress().
  const Entry& addCompressed(KeyframeId id, std::shared_ptr<const CompressedCloud> cloud_C,
                             const Eigen::Isometry3d& T_W_C,
                             std::vector<KeyframeId>* dropped = nullptr);
  // Throws carve::Error naming the id when it is not stored.
  void setPose(KeyframeId id, const Eigen::Isometry3d& T_W_C);
  bool contains(KeyframeId id) const { return entries_.count(id) > 0; }
  // Whether `id` was dropped for the budget (and not stored again). Kept as ranges of ids with
  // no stored id between them, so this costs O(1) memory for increasing ids; an id that was
  // never added but lies between two dropped ones also counts as dropped.
  bool wasDropped(KeyframeId id) const;
  const Entry& get(KeyframeId id) const;  // throws carve::Error when absent
  void clear();                           // entries and the dropped ranges; the counters are kept

  // All entries in insertion order (cheap: clouds are shared, not copied).
  std::vector<Entry> snapshot() const;

  std::size_t size() const { return entries_.size(); }
  std::size_t totalPoints() const { return total_points_; }
  std::size_t memoryBytes() const;  // O(1)
  std::size_t numThinnings() const { return thinnings_; }
  std::uint64_t numDropped() const { return dropped_; }
  KeyframeStoreStats stats() const;

  // The decimation + quantisation add() applies (exposed for tests and benchmarks). The
  // decimation grid is the world's, at the keyframe's pose when it is added.
  std::shared_ptr<const CompressedCloud> compress(const PointCloud& cloud_C,
                                                  const Eigen::Isometry3d& T_W_C) const;

 private:
  // Halves every cloud whose level is below max_level (all: SIZE_MAX levels).
  void thin(int max_level);
  void enforceByteBudget(KeyframeId newest, std::vector<KeyframeId>* dropped);
  void dropOldest(std::vector<KeyframeId>* dropped);
  void noteDropped(KeyframeId id);
  static std::size_t entryBytes(const Entry& entry);

  const Config config_;
  std::map<KeyframeId, Entry> entries_;
  std::deque<KeyframeId> order_;                     // insertion order
  std::map<KeyframeId, KeyframeId> dropped_ranges_;  // first -> last dropped id of a range
  std::size_t total_points_ = 0;
  std::size_t entry_bytes_ = 0;  // sum of entryBytes()
  std::size_t thinnings_ = 0;
  std::uint64_t dropped_ = 0;
};

}  // namespace carve::mapping
