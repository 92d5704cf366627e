#include "carve_ros/core/mapping/octomap_mapper.h"

#include <algorithm>
#include <chrono>
#include <thread>

#include "carve_ros/core/common/error.h"
#include "carve_ros/core/common/log.h"
#include "carve_ros/core/common/thread_priority.h"

namespace carve::mapping {
namespace {

PointCloud dropLowConfidence(const PointCloud& cloud, float min_confidence) {
  if (!cloud.hasConfidence()) return cloud;
  PointCloud out;
  out.reserve(cloud.size());
  for (std::size_t i = 0; i < cloud.size(); ++i) {
    if (!(cloud.confidence[i] >= min_confidence)) continue;
    out.points.push_back(cloud.points[i]);
    if (cloud.hasColors()) out.colors.push_back(cloud.colors[i]);
  }
  return out;
}

Scan toScan(const KeyframeCloudStore::Entry& entry) {
  return Scan{entry.cloud_C->decode().transformed(entry.T_W_C), entry.T_W_C.translation()};
}

}  // namespace

std::string OctomapMapper::Config::validate() const {
  std::string error = integrator.validate();
  if (!error.empty()) return "integrator: " + error;
  error = store.validate();
  if (!error.empty()) return "store: " + error;
  if (rebuild_batch_scans < 1) return "rebuild_batch_scans = 0, expected >= 1";
  if (rebuild_nice < 0 || rebuild_nice > 19) {
    return "rebuild_nice = " + std::to_string(rebuild_nice) + ", expected 0..19";
  }
  if (rebuild_threads < 0 || rebuild_threads > 256) {
    return "rebuild_threads = " + std::to_string(rebuild_threads) + ", expected 0..256";
  }
  return {};
}

OctomapMapper::OctomapMapper(const Config& config)
    : config_(config), store_([&] {
        const std::string error = config.validate();
        if (!error.empty()) throw Error("OctomapMapper config: " + error);
        return config.store;
      }()) {
  rebuild_integrator_config_ = config_.integrator;
  if (config_.rebuild_threads > 0) rebuild_integrator_config_.num_threads = config_.rebuild_threads;
  live_ = std::make_unique<OctomapIntegrator>(config_.integrator);
  worker_ = std::thread([this] { rebuildLoop(); });
}

OctomapMapper::~OctomapMapper() {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    stop_ = true;
  }
  cv_.notify_all();
  worker_.join();
}

IntegrationStats OctomapMapper::insertKeyframe(KeyframeId id, const PointCloud& cloud_C,
                                               const Eigen::Isometry3d& T_W_C) {
  const std::string error = cloud_C.validate();
  if (!error.empty()) throw Error("insertKeyframe " + std::to_string(id) + ": " + error);
  // Compress outside the lock, so a long map lock (a rendering) does not delay it.
  std::shared_ptr<const CompressedCloud> compressed =
      store_.compress(dropLowConfidence(cloud_C, config_.integrator.min_confidence), T_W_C);
  const Scan scan{compressed->decode().transformed(T_W_C), T_W_C.translation()};
  const auto wait_start = std::chrono::steady_clock::now();
  std::unique_lock<std::mutex> lock = lockForWriter();
  const double wait_s =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - wait_start).count();
  ++lock_wait_.inserts;
  lock_wait_.last_wait_s = wait_s;
  lock_wait_.max_wait_s = std::max(lock_wait_.max_wait_s, wait_s);
  if (store_.contains(id)) {
    throw Error("insertKeyframe: keyframe " + std::to_string(id) +
                " is already in the map (move it with updatePoses)");
  }
  std::vector<KeyframeId> dropped;
  store_.addCompressed(id, compressed, T_W_C, &dropped);
  Op op;
  op.id = id;
  history_.push_back(op);
  if (!dropped.empty()) trimHistory();
  return live_->integrate(scan.points_W, scan.sensor_origin_W);
}

void OctomapMapper::trimHistory() {
  // The store drops in insertion order, which is the history's order of keyframes: the
  // dropped ones are always its leading keyframe steps. A clear before them only cleared what
  // they (or earlier dropped ones) integrated, which a rebuild no longer has.
  while (!history_.empty() &&
         (history_.front().is_clear || !store_.contains(history_.front().id))) {
    history_.pop_front();
    ++history_base_;
  }
}

std::size_t OctomapMapper::updatePoses(const std::map<KeyframeId, Eigen::Isometry3d>& T_W_C_by_id) {
  std::size_t ignored = 0;
  {
    std::lock_guard<std::mutex> lock(mutex_);
    for (const auto& [id, pose] : T_W_C_by_id) {
      if (store_.contains(id)) continue;
      if (store_.wasDropped(id)) {
        ++ignored;
        continue;
      }
      throw Error("updatePoses: keyframe " + std::to_string(id) + " is not in the map");
    }
    for (const auto& [id, pose] : T_W_C_by_id) {
      if (store_.contains(id)) store_.setPose(id, pose);
    }
    ignored_pose_updates_ += ignored;
    if (ignored > 0 && ignored == T_W_C_by_id.size()) return ignored;  // nothing stored moved
    rebuild_requested_ = true;
  }
  cv_.notify_all();
  return ignored;
}

void OctomapMapper::requestRebuild() {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    rebuild_requested_ = true;
  }
  cv_.notify_all();
}

bool OctomapMapper::rebuildPending() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return rebuild_requested_ || rebuilding_;
}

void OctomapMapper::waitForRebuild() const {
  std::unique_lock<std::mutex> lock(mutex_);
  cv_.wait(lock, [this] { return !rebuild_requested_ && !rebuilding_; });
}

std::size_t OctomapMapper::rebuildsCompleted() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return rebuilds_completed_;
}

double OctomapMapper::lastRebuildSeconds() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return last_rebuild_s_;
}

bool OctomapMapper::replay(std::uint64_t begin, std::uint64_t end, std::uint64_t generation,
                           OctomapIntegrator* target) {
  std::uint64_t i = begin;
  while (i < end) {
    // Gather up to one batch of consecutive keyframes (or one clear) under the lock.
    std::vector<KeyframeCloudStore::Entry> entries;
    Op clear;
    bool is_clear = false;
    {
      std::lock_guard<std::mutex> lock(mutex_);
      if (stop_ || generation_ != generation) return false;
      i = std::max(i, history_base_);  // steps of dropped keyframes are gone
      if (i >= end) break;
      const auto at = [&](std::uint64_t step) -> const Op& {
        return history_[static_cast<std::size_t>(step - history_base_)];
      };
      if (at(i).is_clear) {
        clear = at(i);
        is_clear = true;
        ++i;
      } else {
        while (i < end && !at(i).is_clear && entries.size() < config_.rebuild_batch_scans) {
          entries.push_back(store_.get(at(i).id));
          ++i;
        }
      }
    }
    if (is_clear) {
      target->clearBoundingBox(clear.min_W, clear.max_W);
      continue;
    }
    std::vector<Scan> scans;
    scans.reserve(entries.size());
    for (const auto& entry : entries) scans.push_back(toScan(entry));
    target->integrateBatch(scans);
  }
  return true;
}

void OctomapMapper::rebuildLoop() {
  // Cannot fail for a validated value (a thread may always lower its own priority).
  if (config_.rebuild_nice > 0) setThreadNice(config_.rebuild_nice);
  std::unique_lock<std::mutex> lock(mutex_);
  while (true) {
    cv_.wait(lock, [this] { return stop_ || rebuild_requested_; });
    if (stop_) return;
    rebuild_requested_ = false;
    rebuilding_ = true;
    const std::uint64_t generation = generation_;
    std::uint64_t done = history_base_;
    std::uint64_t end = historyEnd();
    const std::function<void()> hook = rebuild_hook_;
    lock.unlock();

    const auto start = std::chrono::steady_clock::now();
    auto fresh = std::make_unique<OctomapIntegrator>(rebuild_integrator_config_);
    bool ok = true;
    try {
      // Replay the history; then whatever was added meanwhile, until nothing is left, which is
      // checked under the lock that also swaps the trees.
      bool first_pass = true;
      while (ok) {
        ok = replay(done, end, generation, fresh.get());
        done = end;
        if (first_pass && ok && hook) hook();
        first_pass = false;
        lock.lock();
        if (!ok || stop_ || generation_ != generation) {
          ok = false;
          break;
        }
        if (historyEnd() == done) break;  // keep the lock for the swap
        end = historyEnd();
        lock.unlock();
      }
    } catch (const std::exception& e) {
      CARVE_LOG(kError) << "OctomapMapper: rebuild failed, keeping the current map: " << e.what();
      if (!lock.owns_lock()) lock.lock();
      ok = false;
    }
    if (ok) {
      live_.swap(fresh);
      swapped_since_take_ = true;
      ++rebuilds_completed_;
      last_rebuild_s_ =
          std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    }
    rebuilding_ = false;
    cv_.notify_all();
    // `fresh` now holds the old tree (or the abandoned one): free it without the lock.
    lock.unlock();
    fresh.reset();
    lock.lock();
  }
}

std::unique_lock<std::mutex> OctomapMapper::lockForWriter() const {
  writers_waiting_.fetch_add(1);
  std::unique_lock<std::mutex> lock(mutex_);
  writers_waiting_.fetch_sub(1);
  return lock;
}

void OctomapMapper::yieldToWriters(std::chrono::milliseconds max_wait) const {
  const auto deadline = std::chrono::steady_clock::now() + max_wait;
  while (writers_waiting_.load() > 0 && std::chrono::steady_clock::now() < deadline) {
    std::this_thread::yield();
  }
}

OctomapMapper::LockWaitStats OctomapMapper::lockWaitStats() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return lock_wait_;
}

void OctomapMapper::resetLockWaitStats() {
  std::lock_guard<std::mutex> lock(mutex_);
  lock_wait_ = LockWaitStats{};
}

void OctomapMapper::reset() {
  std::unique_lock<std::mutex> lock = lockForWriter();
  ++generation_;
  history_base_ = historyEnd();
  history_.clear();
  store_.clear();
  live_->reset();
  rebuild_requested_ = false;
}

void OctomapMapper::prune() {
  std::unique_lock<std::mutex> lock = lockForWriter();
  live_->prune();
}

void OctomapMapper::clearBoundingBox(const Eigen::Vector3d& min_W, const Eigen::Vector3d& max_W) {
  std::unique_lock<std::mutex> lock = lockForWriter();
  live_->clearBoundingBox(min_W, max_W);  // validates the box first
  Op op;
  op.is_clear = true;
  op.min_W = min_W;
  op.max_W = max_W;
  history_.push_back(op);
}

void OctomapMapper::save(const std::string& path) const {
  std::lock_guard<std::mutex> lock(mutex_);
  live_->save(path);
}

MapStats OctomapMapper::stats() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return live_->stats();
}

std::size_t OctomapMapper::numKeyframes() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return store_.size();
}

std::size_t OctomapMapper::storedPoints() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return store_.totalPoints();
}

std::size_t OctomapMapper::storeMemoryBytes() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return store_.memoryBytes();
}

OctomapMapper::StoreStats OctomapMapper::storeStats() const {
  std::lock_guard<std::mutex> lock(mutex_);
  StoreStats s;
  s.store = store_.stats();
  s.history_ops = history_.size();
  s.ignored_pose_updates = ignored_pose_updates_;
  return s;
}

void OctomapMapper::setRebuildHookForTest(std::function<void()> hook) {
  std::lock_guard<std::mutex> lock(mutex_);
  rebuild_hook_ = std::move(hook);
}

MapChanges OctomapMapper::takeChanges() {
  std::lock_guard<std::mutex> lock(mutex_);
  return takeChangesLocked();
}

MapChanges OctomapMapper::takeChangesLocked() {
  MapChanges changes = live_->takeChanges();
  if (swapped_since_take_) changes.full = true;
  swapped_since_take_ = false;
  return changes;
}

bool OctomapMapper::hasChanges() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return swapped_since_take_ || live_->hasChanges();
}

}  // namespace carve::mapping
