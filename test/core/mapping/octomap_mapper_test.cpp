#include "carve_ros/core/mapping/octomap_mapper.h"

#include <gtest/gtest.h>

#include <atomic>
#include <chrono>
#include <condition_variable>
#include <functional>
#include <mutex>
#include <thread>

#include <octomap/OcTree.h>

#include "carve_ros/core/common/error.h"
#include "carve_ros/core/mapping/map_agreement.h"
#include "synthetic_room.h"

namespace carve::mapping {
namespace {

using test::SyntheticRoom;

struct Keyframes {
  std::vector<PointCloud> clouds_C;
  std::vector<Eigen::Isometry3d> poses;
};

// Many small keyframes circling the room centre.
Keyframes roomKeyframes(int n) {
  Keyframes k;
  SyntheticRoom room;
  for (int i = 0; i < n; ++i) {
    const double a = 2.0 * M_PI * i / n;
    const Eigen::Isometry3d T =
        SyntheticRoom::lookAt({0.3 * std::cos(a), 0.3 * std::sin(a), 1.2 + 0.1 * std::sin(3 * a)},
                              {std::cos(a + 0.3), std::sin(a + 0.3), -0.4});
    k.poses.push_back(T);
    k.clouds_C.push_back(room.render(T, 80, 60, 45.0));
  }
  return k;
}

Eigen::Isometry3d perturb(const Eigen::Isometry3d& T, int i) {
  return Eigen::Translation3d(0.03 * std::sin(i), 0.02, -0.01) *
         Eigen::AngleAxisd(0.02 * std::cos(i), Eigen::Vector3d::UnitZ()) * T;
}

OctomapMapper::Config smallConfig() {
  OctomapMapper::Config config;
  config.rebuild_batch_scans = 3;
  return config;
}

// Voxel-for-voxel identical log-odds.
void expectSameMap(const octomap::OcTree& a, const octomap::OcTree& b) {
  const MapAgreement agreement = compareMaps(a, b);
  EXPECT_EQ(agreement.agree, agreement.known_union) << agreement.toString();
  for (auto it = a.begin_leafs(), end = a.end_leafs(); it != end; ++it) {
    const auto* node = b.search(it.getKey());
    ASSERT_NE(node, nullptr);
    ASSERT_FLOAT_EQ(node->getLogOdds(), it->getLogOdds());
  }
}

const octomap::OcTree& treeOf(const OctomapIntegrator& m) { return *m.ocTree(); }

TEST(OctomapMapper, RebuildAfterPoseChangeEqualsFreshIntegrationWithNewPoses) {
  const Keyframes k = roomKeyframes(12);
  OctomapMapper mapper(smallConfig());
  for (std::size_t i = 0; i < k.poses.size(); ++i)
    mapper.insertKeyframe(i, k.clouds_C[i], k.poses[i]);
  std::map<KeyframeId, Eigen::Isometry3d> moved;
  for (std::size_t i = 0; i < k.poses.size(); ++i) moved[i] = perturb(k.poses[i], i);
  mapper.updatePoses(moved);
  mapper.waitForRebuild();
  EXPECT_EQ(mapper.rebuildsCompleted(), 1u);
  EXPECT_TRUE(mapper.hasChanges());
  EXPECT_TRUE(mapper.takeChanges().full);
  EXPECT_FALSE(mapper.hasChanges());

  // The stored clouds integrated afresh at the new poses: identical map.
  KeyframeCloudStore store(smallConfig().store);
  OctomapIntegrator fresh(smallConfig().integrator);
  for (std::size_t i = 0; i < k.poses.size(); ++i) {
    const PointCloud stored = store.compress(k.clouds_C[i], k.poses[i])->decode();
    fresh.integrate(stored.transformed(moved[i]), moved[i].translation());
  }
  mapper.withMap([&](const OctomapIntegrator& m) { expectSameMap(treeOf(m), treeOf(fresh)); });

  // And a mapper fed the new poses from the start (decimating on the new grid) agrees closely.
  OctomapMapper direct(smallConfig());
  for (std::size_t i = 0; i < k.poses.size(); ++i)
    direct.insertKeyframe(i, k.clouds_C[i], moved[i]);
  mapper.withMap([&](const OctomapIntegrator& m) {
    direct.withMap([&](const OctomapIntegrator& d) {
      const MapAgreement agreement = compareMaps(m.tree(), d.tree());
      EXPECT_GE(agreement.fraction(), 0.97) << agreement.toString();
    });
  });
}

TEST(OctomapMapper, LiveMapEqualsRebuildWithUnchangedPoses) {
  const Keyframes k = roomKeyframes(6);
  OctomapMapper mapper(smallConfig());
  for (std::size_t i = 0; i < k.poses.size(); ++i)
    mapper.insertKeyframe(i, k.clouds_C[i], k.poses[i]);
  octomap::OcTree before = mapper.withMap([](const OctomapIntegrator& m) { return treeOf(m); });
  mapper.requestRebuild();
  mapper.waitForRebuild();
  mapper.withMap([&](const OctomapIntegrator& m) { expectSameMap(treeOf(m), before); });
}

// Blocks the rebuild thread inside the rebuild (after it replayed the history it started from,
// before it catches up and swaps) until released.
// Declare it before the mapper, so that it outlives the rebuild thread.
class RebuildGate {
 public:
  std::function<void()> hook() {
    return [this] {
      std::unique_lock<std::mutex> lock(mutex_);
      entered_ = true;
      cv_.notify_all();
      cv_.wait(lock, [this] { return released_; });
    };
  }
  void waitUntilEntered() {
    std::unique_lock<std::mutex> lock(mutex_);
    cv_.wait(lock, [this] { return entered_; });
  }
  void release() {
    std::lock_guard<std::mutex> lock(mutex_);
    released_ = true;
    cv_.notify_all();
  }

 private:
  std::mutex mutex_;
  std::condition_variable cv_;
  bool entered_ = false;
  bool released_ = false;
};

TEST(OctomapMapper, KeyframesInsertedDuringARebuildAreNotLost) {
  const Keyframes k = roomKeyframes(40);
  RebuildGate gate;
  OctomapMapper mapper(smallConfig());
  mapper.setRebuildHookForTest(gate.hook());
  const std::size_t first = 20;
  for (std::size_t i = 0; i < first; ++i) mapper.insertKeyframe(i, k.clouds_C[i], k.poses[i]);
  std::map<KeyframeId, Eigen::Isometry3d> moved;
  for (std::size_t i = 0; i < first; ++i) moved[i] = perturb(k.poses[i], i);
  mapper.updatePoses(moved);
  gate.waitUntilEntered();  // the rebuild has replayed keyframes 0..19 and waits
  // Insert (and clear a box) while the rebuild is in progress: they reach the live map at once.
  for (std::size_t i = first; i < k.poses.size(); ++i) {
    EXPECT_TRUE(mapper.rebuildPending());
    mapper.insertKeyframe(i, k.clouds_C[i], k.poses[i]);
    if (i == first + 5) mapper.clearBoundingBox({1.8, -0.5, 0.5}, {2.2, 0.5, 1.5});
  }
  EXPECT_EQ(mapper.rebuildsCompleted(), 0u);
  gate.release();
  mapper.waitForRebuild();
  EXPECT_EQ(mapper.rebuildsCompleted(), 1u);
  EXPECT_EQ(mapper.numKeyframes(), k.poses.size());

  // Expected: all keyframes in order at their final poses, with the clear at its place.
  KeyframeCloudStore store(smallConfig().store);
  OctomapIntegrator expected(smallConfig().integrator);
  for (std::size_t i = 0; i < k.poses.size(); ++i) {
    const Eigen::Isometry3d T = i < first ? moved[i] : k.poses[i];
    const PointCloud stored = store.compress(k.clouds_C[i], k.poses[i])->decode();
    expected.integrate(stored.transformed(T), T.translation());
    if (i == first + 5) expected.clearBoundingBox({1.8, -0.5, 0.5}, {2.2, 0.5, 1.5});
  }
  mapper.withMap([&](const OctomapIntegrator& m) { expectSameMap(treeOf(m), treeOf(expected)); });
}

TEST(OctomapMapper, InsertDoesNotWaitForTheRebuild) {
  const Keyframes k = roomKeyframes(30);
  OctomapMapper::Config config = smallConfig();
  config.rebuild_batch_scans = 1;
  OctomapMapper mapper(config);
  for (std::size_t i = 0; i < 29; ++i) mapper.insertKeyframe(i, k.clouds_C[i], k.poses[i]);
  mapper.requestRebuild();
  // While the rebuild runs, an insert returns and its keyframe is in the live map at once.
  mapper.insertKeyframe(29, k.clouds_C[29], k.poses[29]);
  EXPECT_EQ(mapper.numKeyframes(), 30u);
  mapper.waitForRebuild();
  EXPECT_FALSE(mapper.rebuildPending());
}

TEST(OctomapMapper, ErrorsNameTheKeyframe) {
  const Keyframes k = roomKeyframes(2);
  OctomapMapper mapper(smallConfig());
  mapper.insertKeyframe(3, k.clouds_C[0], k.poses[0]);
  try {
    mapper.insertKeyframe(3, k.clouds_C[1], k.poses[1]);
    FAIL();
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("3"), std::string::npos);
  }
  EXPECT_THROW(mapper.updatePoses({{4, k.poses[0]}}), Error);
  EXPECT_FALSE(mapper.rebuildPending());
}

TEST(OctomapMapper, ResetEmptiesMapAndStore) {
  const Keyframes k = roomKeyframes(10);
  OctomapMapper mapper(smallConfig());
  for (std::size_t i = 0; i < k.poses.size(); ++i)
    mapper.insertKeyframe(i, k.clouds_C[i], k.poses[i]);
  mapper.requestRebuild();
  mapper.reset();  // also abandons the rebuild
  mapper.waitForRebuild();
  EXPECT_EQ(mapper.stats().known_voxels, 0u);
  EXPECT_EQ(mapper.numKeyframes(), 0u);
  EXPECT_EQ(mapper.storedPoints(), 0u);
  mapper.insertKeyframe(0, k.clouds_C[0], k.poses[0]);  // ids are free again
  EXPECT_GT(mapper.stats().known_voxels, 0u);
}

TEST(OctomapMapper, DropsLowConfidencePointsBeforeStoring) {
  OctomapMapper::Config config = smallConfig();
  config.integrator.min_confidence = 0.5f;
  OctomapMapper mapper(config);
  PointCloud cloud;
  cloud.points = {Eigen::Vector3f(0.0f, 0.0f, 1.0f), Eigen::Vector3f(0.5f, 0.0f, 1.0f)};
  cloud.confidence = {0.9f, 0.1f};
  mapper.insertKeyframe(0, cloud, Eigen::Isometry3d::Identity());
  EXPECT_EQ(mapper.storedPoints(), 1u);
}

// The map as a fresh integrator builds it from the given stored clouds and poses.
void integrateStored(OctomapIntegrator* target, const KeyframeCloudStore::Entry& entry) {
  target->integrate(entry.cloud_C->decode().transformed(entry.T_W_C), entry.T_W_C.translation());
}

OctomapMapper::Config budgetConfig(std::size_t max_bytes) {
  OctomapMapper::Config config = smallConfig();
  config.store.max_bytes = max_bytes;
  return config;
}

TEST(OctomapMapper, ByteBudgetBoundsStoreAndHistoryAndTheMapStillIntegrates) {
  const Keyframes k = roomKeyframes(40);
  // One keyframe's stored size, to size a budget of about six.
  std::size_t one = 0;
  {
    OctomapMapper probe(smallConfig());
    probe.insertKeyframe(0, k.clouds_C[0], k.poses[0]);
    one = probe.storeMemoryBytes();
  }
  const std::size_t budget = 6 * one;
  OctomapMapper mapper(budgetConfig(budget));
  KeyframeCloudStore store(smallConfig().store);
  OctomapIntegrator expected(smallConfig().integrator);  // the live map: full stored clouds
  for (std::size_t i = 0; i < k.poses.size(); ++i) {
    mapper.insertKeyframe(i, k.clouds_C[i], k.poses[i]);
    const PointCloud stored = store.compress(k.clouds_C[i], k.poses[i])->decode();
    expected.integrate(stored.transformed(k.poses[i]), k.poses[i].translation());
    if (i == 30) {
      mapper.clearBoundingBox({1.8, -0.5, 0.5}, {2.2, 0.5, 1.5});
      expected.clearBoundingBox({1.8, -0.5, 0.5}, {2.2, 0.5, 1.5});
    }
    const OctomapMapper::StoreStats stats = mapper.storeStats();
    EXPECT_LE(stats.store.bytes, budget);
    // History: one step per stored keyframe (+ the clear once it is among them).
    EXPECT_LE(stats.history_ops, stats.store.entries + 1);
    EXPECT_GE(stats.history_ops, stats.store.entries);
  }
  const OctomapMapper::StoreStats stats = mapper.storeStats();
  EXPECT_GT(stats.store.dropped, 0u);
  EXPECT_EQ(stats.store.dropped + stats.store.entries, k.poses.size());
  EXPECT_EQ(stats.store.max_bytes, budget);
  EXPECT_LT(stats.store.entries, k.poses.size());
  // Drops never touch the live map: it holds every keyframe as integrated.
  mapper.withMap([&](const OctomapIntegrator& m) { expectSameMap(treeOf(m), treeOf(expected)); });
}

TEST(OctomapMapper, UpdatePosesIgnoresDroppedKeyframesAndRebuildsWhatIsStored) {
  const Keyframes k = roomKeyframes(30);
  std::size_t one = 0;
  {
    OctomapMapper probe(smallConfig());
    probe.insertKeyframe(0, k.clouds_C[0], k.poses[0]);
    one = probe.storeMemoryBytes();
  }
  OctomapMapper mapper(budgetConfig(5 * one));
  for (std::size_t i = 0; i < k.poses.size(); ++i)
    mapper.insertKeyframe(i, k.clouds_C[i], k.poses[i]);
  ASSERT_GT(mapper.storeStats().store.dropped, 0u);
  const std::size_t stored = mapper.numKeyframes();
  // A loop closure re-poses every keyframe, old and new: the dropped ones are ignored.
  std::map<KeyframeId, Eigen::Isometry3d> moved;
  for (std::size_t i = 0; i < k.poses.size(); ++i) moved[i] = perturb(k.poses[i], i);
  EXPECT_EQ(mapper.updatePoses(moved), k.poses.size() - stored);
  EXPECT_EQ(mapper.storeStats().ignored_pose_updates, k.poses.size() - stored);
  mapper.waitForRebuild();
  EXPECT_EQ(mapper.rebuildsCompleted(), 1u);
  // Documented: the rebuild integrates only the stored keyframes (as stored: thinned).
  OctomapIntegrator expected(smallConfig().integrator);
  OctomapMapper::Config config = budgetConfig(5 * one);
  KeyframeCloudStore replica(config.store);
  for (std::size_t i = 0; i < k.poses.size(); ++i) {
    replica.add(i, k.clouds_C[i], k.poses[i]);
  }
  ASSERT_EQ(replica.size(), stored);
  for (auto entry : replica.snapshot()) {
    entry.T_W_C = moved[entry.id];
    integrateStored(&expected, entry);
  }
  mapper.withMap([&](const OctomapIntegrator& m) { expectSameMap(treeOf(m), treeOf(expected)); });
  // Only dropped ids: nothing moves, no rebuild. An id never inserted is still an error.
  EXPECT_EQ(mapper.updatePoses({{0, k.poses[0]}, {1, k.poses[1]}}), 2u);
  EXPECT_FALSE(mapper.rebuildPending());
  EXPECT_THROW(mapper.updatePoses({{1000, k.poses[0]}}), Error);
  // reset() forgets the dropped ids too.
  mapper.reset();
  EXPECT_THROW(mapper.updatePoses({{0, k.poses[0]}}), Error);
  EXPECT_EQ(mapper.storeStats().history_ops, 0u);
}

TEST(OctomapMapper, RebuildSurvivesKeyframesDroppedWhileItRuns) {
  const Keyframes k = roomKeyframes(40);
  std::size_t one = 0;
  {
    OctomapMapper probe(smallConfig());
    probe.insertKeyframe(0, k.clouds_C[0], k.poses[0]);
    one = probe.storeMemoryBytes();
  }
  const OctomapMapper::Config config = budgetConfig(4 * one);
  RebuildGate gate;
  OctomapMapper mapper(config);
  mapper.setRebuildHookForTest(gate.hook());
  KeyframeCloudStore replica(config.store);  // the same decisions as the mapper's store
  for (std::size_t i = 0; i < 10; ++i) {
    mapper.insertKeyframe(i, k.clouds_C[i], k.poses[i]);
    replica.add(i, k.clouds_C[i], k.poses[i]);
  }
  const auto replayed = replica.snapshot();  // what the rebuild starts from
  mapper.requestRebuild();
  gate.waitUntilEntered();
  // Meanwhile: enough keyframes that the store drops what the rebuild replayed and even most
  // of the ones inserted meanwhile, before the rebuild catches up with them.
  for (std::size_t i = 10; i < k.poses.size(); ++i) {
    mapper.insertKeyframe(i, k.clouds_C[i], k.poses[i]);
    replica.add(i, k.clouds_C[i], k.poses[i]);
  }
  ASSERT_FALSE(replica.contains(10));
  gate.release();
  mapper.waitForRebuild();
  EXPECT_EQ(mapper.rebuildsCompleted(), 1u);  // not "rebuild failed"
  // The rebuilt map: what the rebuild replayed first, then the keyframes still stored when it
  // caught up (the dropped steps are skipped).
  OctomapIntegrator expected(config.integrator);
  for (const auto& entry : replayed) integrateStored(&expected, entry);
  for (const auto& entry : replica.snapshot()) integrateStored(&expected, entry);
  mapper.withMap([&](const OctomapIntegrator& m) { expectSameMap(treeOf(m), treeOf(expected)); });
  EXPECT_LE(mapper.storeStats().store.bytes, 4 * one);
}

// Every leaf of `a` has the same log-odds in `b` (at whatever depth `b` holds it), and back.
void expectSameVoxels(const octomap::OcTree& a, const octomap::OcTree& b) {
  std::size_t checked = 0;
  for (auto it = a.begin_leafs(), end = a.end_leafs(); it != end; ++it) {
    const auto* node = b.search(it.getKey(), it.getDepth());
    ASSERT_NE(node, nullptr);
    ASSERT_FLOAT_EQ(node->getLogOdds(), it->getLogOdds());
    ++checked;
  }
  for (auto it = b.begin_leafs(), end = b.end_leafs(); it != end; ++it) {
    const auto* node = a.search(it.getKey(), it.getDepth());
    ASSERT_NE(node, nullptr);
    if (it.getDepth() == b.getTreeDepth()) {
      ASSERT_FLOAT_EQ(node->getLogOdds(), it->getLogOdds());
    }
  }
  EXPECT_GT(checked, 0u);
}

TEST(OctomapMapper, PruneKeepsEveryVoxelUsesLessMemoryAndReportsNoChange) {
  const Keyframes k = roomKeyframes(20);
  OctomapMapper mapper(smallConfig());
  for (std::size_t i = 0; i < k.poses.size(); ++i)
    mapper.insertKeyframe(i, k.clouds_C[i], k.poses[i]);
  mapper.takeChanges();
  const octomap::OcTree before =
      mapper.withMap([](const OctomapIntegrator& m) { return treeOf(m); });
  const std::size_t bytes_before = before.memoryUsage();
  mapper.prune();
  EXPECT_FALSE(mapper.hasChanges());  // same voxels: nothing to republish
  mapper.withMap([&](const OctomapIntegrator& m) {
    EXPECT_LT(treeOf(m).memoryUsage(), bytes_before);
    EXPECT_LT(treeOf(m).getNumLeafNodes(), before.getNumLeafNodes());
    expectSameVoxels(before, treeOf(m));
  });
  // And integration after a prune gives the map integration without it gives.
  OctomapMapper unpruned(smallConfig());
  for (std::size_t i = 0; i < k.poses.size(); ++i)
    unpruned.insertKeyframe(i, k.clouds_C[i], k.poses[i]);
  const Keyframes more = roomKeyframes(7);
  for (std::size_t i = 0; i < more.poses.size(); ++i) {
    mapper.insertKeyframe(100 + i, more.clouds_C[i], more.poses[i]);
    unpruned.insertKeyframe(100 + i, more.clouds_C[i], more.poses[i]);
  }
  mapper.withMap([&](const OctomapIntegrator& m) {
    unpruned.withMap([&](const OctomapIntegrator& u) { expectSameVoxels(treeOf(u), treeOf(m)); });
  });
}

TEST(OctomapMapper, PruneFromATimerThreadBesideInsertsAndRebuilds) {
  const Keyframes k = roomKeyframes(30);
  OctomapMapper mapper(smallConfig());
  std::atomic<bool> done{false};
  std::atomic<int> prunes{0};
  std::thread timer([&] {
    while (!done) {
      mapper.prune();
      ++prunes;
      std::this_thread::yield();
    }
  });
  for (std::size_t i = 0; i < k.poses.size(); ++i) {
    mapper.insertKeyframe(i, k.clouds_C[i], k.poses[i]);
    if (i == 15) mapper.requestRebuild();
  }
  mapper.waitForRebuild();
  done = true;
  timer.join();
  EXPECT_GT(prunes.load(), 0);
  // Same voxels as a mapper that never pruned (the rebuild replays the same history).
  OctomapMapper reference(smallConfig());
  for (std::size_t i = 0; i < k.poses.size(); ++i)
    reference.insertKeyframe(i, k.clouds_C[i], k.poses[i]);
  mapper.withMap([&](const OctomapIntegrator& m) {
    reference.withMap([&](const OctomapIntegrator& r) { expectSameVoxels(treeOf(r), treeOf(m)); });
  });
}

}  // namespace
}  // namespace carve::mapping
