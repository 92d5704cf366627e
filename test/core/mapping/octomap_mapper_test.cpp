#include "carve_ros/core/mapping/octomap_mapper.h"

#include <gtest/gtest.h>

#include <chrono>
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

TEST(OctomapMapper, KeyframesInsertedDuringARebuildAreNotLost) {
  const Keyframes k = roomKeyframes(40);
  OctomapMapper mapper(smallConfig());
  const std::size_t first = 20;
  for (std::size_t i = 0; i < first; ++i) mapper.insertKeyframe(i, k.clouds_C[i], k.poses[i]);
  std::map<KeyframeId, Eigen::Isometry3d> moved;
  for (std::size_t i = 0; i < first; ++i) moved[i] = perturb(k.poses[i], i);
  mapper.updatePoses(moved);
  // Keep inserting (and clear a box) while the rebuild runs.
  bool overlapped = false;
  for (std::size_t i = first; i < k.poses.size(); ++i) {
    overlapped = overlapped || mapper.rebuildPending();
    mapper.insertKeyframe(i, k.clouds_C[i], k.poses[i]);
    if (i == first + 5) mapper.clearBoundingBox({1.8, -0.5, 0.5}, {2.2, 0.5, 1.5});
  }
  mapper.waitForRebuild();
  EXPECT_EQ(mapper.numKeyframes(), k.poses.size());
  if (!overlapped) GTEST_SKIP() << "the rebuild finished before the second insert (fast machine)";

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

}  // namespace
}  // namespace carve::mapping
