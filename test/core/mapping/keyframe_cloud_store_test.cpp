#include "carve_ros/core/mapping/keyframe_cloud_store.h"

#include <gtest/gtest.h>

#include <set>
#include <tuple>

#include "carve_ros/core/common/error.h"
#include "synthetic_room.h"

namespace carve::mapping {
namespace {

TEST(KeyframeCloudStore, DecimatesPerWorldVoxelAndQuantisesFinely) {
  KeyframeCloudStore::Config config;
  config.voxel_size_m = 0.025;
  KeyframeCloudStore store(config);
  test::SyntheticRoom room;
  const auto T_W_C = test::SyntheticRoom::poses()[0];
  const PointCloud cloud_C = room.render(T_W_C, 320, 240, 180.0);
  const auto& entry = store.add(7, cloud_C, T_W_C);
  EXPECT_LT(entry.cloud_C->size(), cloud_C.size());
  EXPECT_EQ(store.totalPoints(), entry.cloud_C->size());
  EXPECT_LE(entry.cloud_C->step_m, 0.001f + 1e-9f);
  // Every world voxel of the decimation grid that held a point holds exactly one centroid.
  auto cell = [&](const Eigen::Vector3f& p_C) {
    const Eigen::Vector3d q = T_W_C * p_C.cast<double>();
    return Eigen::Vector3i((q / 0.025).array().floor().cast<int>());
  };
  std::set<std::tuple<int, int, int>> full, kept;
  for (const auto& p : cloud_C.points) {
    const auto c = cell(p);
    full.insert({c.x(), c.y(), c.z()});
  }
  const PointCloud decoded = entry.cloud_C->decode();
  for (const auto& p : decoded.points) {
    const auto c = cell(p);
    kept.insert({c.x(), c.y(), c.z()});
  }
  // Quantisation (0.5 mm) may push a few centroids that sit on a border into a neighbour.
  EXPECT_GE(static_cast<double>(kept.size()), 0.99 * full.size());
  EXPECT_LE(kept.size(), full.size() + full.size() / 100);
  EXPECT_EQ(decoded.size(), full.size());
  // 6 bytes per point plus a small header.
  EXPECT_LT(entry.cloud_C->memoryBytes(), 6 * decoded.size() + 256);
}

TEST(KeyframeCloudStore, KeepsEveryPointWithoutDecimation) {
  KeyframeCloudStore::Config config;
  config.voxel_size_m = 0.0;
  KeyframeCloudStore store(config);
  PointCloud cloud;
  cloud.points = {Eigen::Vector3f(0.1234f, -2.5f, 3.0f), Eigen::Vector3f(40.0f, 0.0f, 1.0f)};
  cloud.colors = {Rgb{1, 2, 3}, Rgb{4, 5, 6}};
  const auto& entry = store.add(1, cloud, Eigen::Isometry3d::Identity());
  const PointCloud decoded = entry.cloud_C->decode();
  ASSERT_EQ(decoded.size(), 2u);
  // 40 m does not fit 1 mm steps in int16: the step grows to keep the range.
  EXPECT_GT(entry.cloud_C->step_m, 0.001f);
  for (std::size_t i = 0; i < 2; ++i) {
    EXPECT_LE((decoded.points[i] - cloud.points[i]).cwiseAbs().maxCoeff(),
              0.5f * entry.cloud_C->step_m + 1e-6f);
  }
  EXPECT_EQ(decoded.colors[1], (Rgb{4, 5, 6}));
}

TEST(KeyframeCloudStore, CapThinsEveryCloud) {
  KeyframeCloudStore::Config config;
  config.voxel_size_m = 0.0;
  config.max_total_points = 1000;
  KeyframeCloudStore store(config);
  PointCloud cloud;
  for (int i = 0; i < 400; ++i) cloud.points.emplace_back(0.01f * i, 0.0f, 1.0f);
  store.add(1, cloud, Eigen::Isometry3d::Identity());
  store.add(2, cloud, Eigen::Isometry3d::Identity());
  EXPECT_EQ(store.totalPoints(), 800u);
  store.add(3, cloud, Eigen::Isometry3d::Identity());
  EXPECT_LE(store.totalPoints(), 1000u);
  EXPECT_EQ(store.numThinnings(), 1u);
  EXPECT_EQ(store.get(1).cloud_C->size(), 200u);
  EXPECT_EQ(store.get(3).cloud_C->size(), 200u);
}

TEST(KeyframeCloudStore, PosesAndIdsAreChecked) {
  KeyframeCloudStore store(KeyframeCloudStore::Config{});
  PointCloud cloud;
  cloud.points = {Eigen::Vector3f(0.0f, 0.0f, 1.0f)};
  store.add(5, cloud, Eigen::Isometry3d::Identity());
  EXPECT_THROW(store.add(5, cloud, Eigen::Isometry3d::Identity()), Error);
  EXPECT_THROW(store.setPose(6, Eigen::Isometry3d::Identity()), Error);
  Eigen::Isometry3d moved = Eigen::Isometry3d::Identity();
  moved.translation() = Eigen::Vector3d(1.0, 2.0, 3.0);
  store.setPose(5, moved);
  EXPECT_TRUE(store.get(5).T_W_C.isApprox(moved));
  ASSERT_EQ(store.snapshot().size(), 1u);
  store.clear();
  EXPECT_EQ(store.size(), 0u);
  EXPECT_EQ(store.totalPoints(), 0u);
}

}  // namespace
}  // namespace carve::mapping

namespace carve::mapping {
namespace {

PointCloud lineCloud(int n, float z = 1.0f) {
  PointCloud cloud;
  for (int i = 0; i < n; ++i) cloud.points.emplace_back(0.01f * i, 0.0f, z);
  return cloud;
}

TEST(KeyframeCloudStore, ByteBudgetThinsToTheFloorThenDropsTheOldest) {
  KeyframeCloudStore::Config config;
  config.voxel_size_m = 0.0;
  config.max_thin_levels = 2;
  // Room for ~10 clouds of 1000 points at 6 B, or ~40 at the 1/4 floor.
  config.max_bytes = 60000;
  KeyframeCloudStore store(config);
  const PointCloud cloud = lineCloud(1000);
  for (KeyframeId id = 0; id < 200; ++id) {
    std::vector<KeyframeId> dropped;
    store.add(id, cloud, Eigen::Isometry3d::Identity(), &dropped);
    EXPECT_LE(store.memoryBytes(), config.max_bytes) << "after " << id;
    EXPECT_TRUE(store.contains(id));  // the entry just added is never dropped
    for (KeyframeId d : dropped) {
      EXPECT_FALSE(store.contains(d));
      EXPECT_TRUE(store.wasDropped(d));
    }
  }
  EXPECT_GT(store.numDropped(), 0u);
  EXPECT_EQ(store.numDropped() + store.size(), 200u);
  // Oldest dropped first: what is left are the newest ids, at the floor (1/4 of a cloud) but
  // for the newest, which is halved only as far as the budget needs.
  const auto entries = store.snapshot();
  ASSERT_FALSE(entries.empty());
  std::size_t points = 0;
  for (std::size_t i = 0; i < entries.size(); ++i) {
    EXPECT_EQ(entries[i].id, static_cast<KeyframeId>(200 - entries.size() + i));
    EXPECT_LE(entries[i].thin_level, 2);
    if (i + 1 < entries.size()) {
      EXPECT_EQ(entries[i].thin_level, 2) << i;
    }
    EXPECT_EQ(entries[i].cloud_C->size(), 1000u >> entries[i].thin_level);
    points += entries[i].cloud_C->size();
  }
  EXPECT_GT(entries.size(), 20u);  // the floor keeps many more keyframes than 10
  EXPECT_TRUE(store.wasDropped(0));
  EXPECT_FALSE(store.wasDropped(199));  // stored
  EXPECT_FALSE(store.wasDropped(500));  // never added
  EXPECT_FALSE(store.wasDropped(-1));
  const KeyframeStoreStats stats = store.stats();
  EXPECT_EQ(stats.entries, store.size());
  EXPECT_EQ(stats.points, store.totalPoints());
  EXPECT_EQ(stats.points, points);
  EXPECT_EQ(stats.bytes, store.memoryBytes());
  EXPECT_EQ(stats.max_bytes, config.max_bytes);
  EXPECT_EQ(stats.dropped, store.numDropped());
  EXPECT_GE(stats.thinnings, 2u);
  // Moving a dropped keyframe is an error at the store level (the mapper ignores it).
  EXPECT_THROW(store.setPose(0, Eigen::Isometry3d::Identity()), Error);
  store.clear();
  EXPECT_EQ(store.memoryBytes(), 0u);
  EXPECT_FALSE(store.wasDropped(0));
}

TEST(KeyframeCloudStore, FirstThinningDegradesEveryCloudEvenly) {
  KeyframeCloudStore::Config config;
  config.voxel_size_m = 0.0;
  KeyframeCloudStore::Config probe = config;
  KeyframeCloudStore unbounded(probe);
  const PointCloud cloud = lineCloud(1000);
  for (KeyframeId id = 0; id < 4; ++id) unbounded.add(id, cloud, Eigen::Isometry3d::Identity());
  // A budget just under four full clouds: the fourth add halves all four, drops none.
  config.max_bytes = unbounded.memoryBytes() - 1;
  KeyframeCloudStore store(config);
  for (KeyframeId id = 0; id < 4; ++id) store.add(id, cloud, Eigen::Isometry3d::Identity());
  EXPECT_EQ(store.numDropped(), 0u);
  EXPECT_EQ(store.numThinnings(), 1u);
  for (KeyframeId id = 0; id < 4; ++id) {
    EXPECT_EQ(store.get(id).cloud_C->size(), 500u);
    EXPECT_EQ(store.get(id).thin_level, 1);
  }
  EXPECT_LT(store.memoryBytes(), unbounded.memoryBytes() * 0.6);
}

TEST(KeyframeCloudStore, AnEntryLargerThanTheBudgetIsKeptAlone) {
  KeyframeCloudStore::Config config;
  config.voxel_size_m = 0.0;
  config.max_bytes = 100;  // less than any entry
  KeyframeCloudStore store(config);
  store.add(1, lineCloud(1000), Eigen::Isometry3d::Identity());
  EXPECT_EQ(store.size(), 1u);
  EXPECT_EQ(store.get(1).cloud_C->size(), 250u);  // thinned to the floor, not below
  store.add(2, lineCloud(1000), Eigen::Isometry3d::Identity());
  EXPECT_EQ(store.size(), 1u);
  EXPECT_TRUE(store.contains(2));
  EXPECT_TRUE(store.wasDropped(1));
  EXPECT_TRUE(KeyframeCloudStore::Config{}.validate().empty());
  KeyframeCloudStore::Config bad;
  bad.max_thin_levels = -1;
  EXPECT_NE(bad.validate().find("max_thin_levels"), std::string::npos);
}

TEST(KeyframeCloudStore, DroppedIdsAreTrackedForAnyIdOrder) {
  KeyframeCloudStore::Config config;
  config.voxel_size_m = 0.0;
  config.max_thin_levels = 0;  // drop at once
  KeyframeCloudStore one(config);
  one.add(0, lineCloud(100), Eigen::Isometry3d::Identity());
  config.max_bytes = 3 * one.memoryBytes();  // about three entries
  KeyframeCloudStore store(config);
  // Insertion order is not id order (stamps from two sources, a bag loop with offset ids).
  const std::vector<KeyframeId> ids = {50, 10, 70, 30, 90, 20, 80, 60};
  for (KeyframeId id : ids) store.add(id, lineCloud(100), Eigen::Isometry3d::Identity());
  ASSERT_GT(store.numDropped(), 0u);
  std::size_t dropped = 0;
  for (KeyframeId id : ids) {
    EXPECT_NE(store.contains(id), store.wasDropped(id)) << id;
    dropped += store.wasDropped(id);
  }
  EXPECT_EQ(dropped, store.numDropped());
  // Oldest first: the first inserted are gone, the last inserted stay.
  EXPECT_TRUE(store.wasDropped(50));
  EXPECT_TRUE(store.contains(60));
  EXPECT_LE(store.memoryBytes(), config.max_bytes);
}

}  // namespace
}  // namespace carve::mapping
