#pragma once

#include <atomic>
#include <chrono>
#include <condition_variable>
#include <cstddef>
#include <cstdint>
#include <deque>
#include <functional>
#include <map>
#include <memory>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include <Eigen/Geometry>

#include "carve_ros/core/mapping/keyframe_cloud_store.h"
#include "carve_ros/core/mapping/octomap_integrator.h"

namespace carve::mapping {

// The correctable map: an OctomapIntegrator fed with keyframe clouds, each kept (compressed, in
// its camera frame) with its pose, so that when poses change (a re-aligned window, a loop
// closure) the map is rebuilt from the stored clouds in a background thread. The rebuild fills
// a second tree; keyframes inserted (and boxes cleared) meanwhile go into the live tree and are
// replayed into the new one before the two are swapped under the lock, so nothing is lost and
// insertKeyframe never waits for a rebuild. What the map integrates is exactly what it stores
// (the decimated, quantised cloud), so a rebuild equals a fresh integration with the new poses.
//
// Bounded memory: with store.max_bytes the store thins and then drops its oldest keyframes (see
// KeyframeCloudStore). A dropped keyframe stays in the live map as it was integrated; its step
// in the history is discarded with it (and clears that only preceded dropped keyframes), so the
// history is bounded by the store. A REBUILD KEEPS ONLY WHAT IS STORED: it integrates the
// stored keyframes (and the clears among them) into an empty tree, so after drops the voxels
// seen only by dropped keyframes are not in the rebuilt map. Size max_bytes for the stretch of
// the run a correction may re-pose (bytes per keyframe: storeStats()). updatePoses ignores (and
// counts) dropped ids, so a loop closure over old keyframes still moves the stored ones.
//
// Thread-safe: every public method may be called from any thread. prune() may run on a timer
// thread beside inserts and rebuilds: it only compacts the live tree under the lock (same
// voxels, no change reported).
class OctomapMapper {
 public:
  struct Config {
    OctomapIntegrator::Config integrator;
    KeyframeCloudStore::Config store;
    std::size_t rebuild_batch_scans = 8;  // keyframes per integrateBatch during a rebuild
    int rebuild_threads = 0;  // threads of the rebuild's integrator; 0 = integrator.num_threads
    int rebuild_nice = 0;     // the rebuild thread's CPU priority (setThreadNice; 0 unchanged)
    std::string validate() const;
  };

  // The store's share of diagnostics, plus the mapper's own bookkeeping.
  struct StoreStats {
    KeyframeStoreStats store;
    std::size_t history_ops = 0;             // steps a rebuild replays (keyframes + clears)
    std::uint64_t ignored_pose_updates = 0;  // updatePoses ids that had been dropped
  };

  explicit OctomapMapper(const Config& config);
  ~OctomapMapper();  // stops a running rebuild
  OctomapMapper(const OctomapMapper&) = delete;
  OctomapMapper& operator=(const OctomapMapper&) = delete;

  const Config& config() const { return config_; }

  // Drops points under integrator.min_confidence, stores the cloud and integrates it from the
  // camera centre. Throws carve::Error if `id` is already in the map.
  IntegrationStats insertKeyframe(KeyframeId id, const PointCloud& cloud_C,
                                  const Eigen::Isometry3d& T_W_C);

  // Moves keyframes and starts a background rebuild (queued behind a running one). Ids dropped
  // from the store are ignored and counted (returned, and in storeStats()); no rebuild when
  // nothing stored moved. Throws carve::Error naming the first id that was never in the map,
  // before moving anything.
  std::size_t updatePoses(const std::map<KeyframeId, Eigen::Isometry3d>& T_W_C_by_id);
  void requestRebuild();        // rebuild with the current poses
  bool rebuildPending() const;  // requested or running
  void waitForRebuild() const;  // until no rebuild is requested or running
  std::size_t rebuildsCompleted() const;
  double lastRebuildSeconds() const;

  void reset();  // empties the map and the store, abandons a running rebuild
  // octomap's prune of the live tree: less memory, the same voxels (every leaf keeps its
  // log-odds; integration expands pruned nodes where updates reach them). Takes the lock for one
  // pass over the tree; hasChanges() stays false (no voxel changed) and the next takeChanges()
  // says `restructured`. A rebuild's new tree is not pruned until the next call.
  void prune();
  // octomap_server's ~clear_bbx; recorded, so a rebuild clears the box again at the same point.
  void clearBoundingBox(const Eigen::Vector3d& min_W, const Eigen::Vector3d& max_W);
  void save(const std::string& path) const;  // .bt or .ot

  MapStats stats() const;
  std::size_t numKeyframes() const;
  std::size_t storedPoints() const;
  std::size_t storeMemoryBytes() const;
  StoreStats storeStats() const;
  // Changes since the last call; `full` after a rebuild swap or reset.
  MapChanges takeChanges();
  bool hasChanges() const;  // cheap: whether takeChanges() would report anything

  // How long insertKeyframe waited for the map lock (readers such as a renderer, a rebuild's
  // swap), since construction or the last resetLockWaitStats().
  struct LockWaitStats {
    std::uint64_t inserts = 0;
    double max_wait_s = 0.0;
    double last_wait_s = 0.0;
  };
  LockWaitStats lockWaitStats() const;
  void resetLockWaitStats();

  // Runs fn(const OctomapIntegrator&) under the map lock (renderings, serialisation): the map
  // does not change meanwhile. Keep it short: it blocks insertKeyframe.
  template <typename Fn>
  decltype(auto) withMap(Fn&& fn) const {
    std::lock_guard<std::mutex> lock(mutex_);
    return fn(static_cast<const OctomapIntegrator&>(*live_));
  }

  // Runs fn(const OctomapIntegrator&, MapChanges) under the map lock, with the changes taken
  // since the last take in the same lock hold (so the map fn sees is exactly the one those
  // changes lead to). For incremental renderers (IncrementalMapRenderer).
  template <typename Fn>
  decltype(auto) withMapAndChanges(Fn&& fn) {
    std::lock_guard<std::mutex> lock(mutex_);
    return fn(static_cast<const OctomapIntegrator&>(*live_), takeChangesLocked());
  }
  // Returns once no insertKeyframe / clearBoundingBox / reset / prune is waiting for the lock
  // (or after `max_wait`): a reader that locks the map in slices calls it between slices, so
  // writers are not starved by a reader that unlocks and relocks at once.
  void yieldToWriters(std::chrono::milliseconds max_wait = std::chrono::milliseconds(200)) const;

  // Tests only: called on the rebuild thread, without the lock, after the rebuild has replayed
  // the history it started from and before it replays what came meanwhile and swaps the trees
  // (so a test can insert keyframes "during" a rebuild deterministically). Empty = none.
  void setRebuildHookForTest(std::function<void()> hook);

 private:
  // One step of the map's history, replayed in order by a rebuild.
  struct Op {
    bool is_clear = false;
    KeyframeId id = 0;
    Eigen::Vector3d min_W = Eigen::Vector3d::Zero();
    Eigen::Vector3d max_W = Eigen::Vector3d::Zero();
  };

  void rebuildLoop();
  MapChanges takeChangesLocked();
  // Locks mutex_ for a writer: counted in writers_waiting_ while it waits.
  std::unique_lock<std::mutex> lockForWriter() const;
  // Applies ops [begin, end) (absolute step numbers) to `target`, with clouds and poses looked
  // up under the lock; steps discarded meanwhile (dropped keyframes) are skipped.
  bool replay(std::uint64_t begin, std::uint64_t end, std::uint64_t generation,
              OctomapIntegrator* target);
  // Discards the leading steps whose keyframe left the store (and clears before them).
  void trimHistory();
  std::uint64_t historyEnd() const { return history_base_ + history_.size(); }

  const Config config_;
  OctomapIntegrator::Config rebuild_integrator_config_;

  mutable std::mutex mutex_;
  mutable std::condition_variable cv_;
  mutable std::atomic<int> writers_waiting_{0};
  LockWaitStats lock_wait_;  // under mutex_
  std::unique_ptr<OctomapIntegrator> live_;
  KeyframeCloudStore store_;
  std::deque<Op> history_;
  std::uint64_t history_base_ = 0;  // absolute step number of history_.front()
  std::uint64_t ignored_pose_updates_ = 0;
  std::function<void()> rebuild_hook_;
  std::uint64_t generation_ = 0;  // bumped by reset(): a rebuild of an older one is dropped
  bool rebuild_requested_ = false;
  bool rebuilding_ = false;
  bool stop_ = false;
  bool swapped_since_take_ = false;
  std::size_t rebuilds_completed_ = 0;
  double last_rebuild_s_ = 0.0;
  std::thread worker_;
};

}  // namespace carve::mapping
