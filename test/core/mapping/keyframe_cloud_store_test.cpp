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
