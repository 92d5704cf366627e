#include "carve_ros/core/stream/keyframe_pose_store.h"

#include <cstdint>

#include <gtest/gtest.h>

namespace carve::stream {
namespace {

TEST(KeyframePoseStore, BoundDropsTheOldestIds) {
  KeyframePoseStore store(3);
  for (const std::int64_t id : {5, 1, 7, 3, 9}) {
    KeyframePose e;
    e.keyframe_id = id;
    e.stamp_ns = id * 10;
    store.set(e);
  }
  // Newest three ids: 5, 7, 9 (1 and 3 were the oldest when the bound was hit).
  const auto entries = store.entries();
  ASSERT_EQ(entries.size(), 3u);
  EXPECT_EQ(entries[0].keyframe_id, 5);
  EXPECT_EQ(entries[2].keyframe_id, 9);
  EXPECT_EQ(store.numDropped(), 2u);
  // Replacing a kept id does not drop anything.
  KeyframePose again;
  again.keyframe_id = 7;
  store.set(again);
  EXPECT_EQ(store.size(), 3u);
  EXPECT_EQ(store.numDropped(), 2u);
  // Unbounded keeps all.
  KeyframePoseStore all;
  for (int id = 0; id < 1000; ++id) {
    KeyframePose e;
    e.keyframe_id = id;
    all.set(e);
  }
  EXPECT_EQ(all.size(), 1000u);
  EXPECT_EQ(all.numDropped(), 0u);
}

// The export is the one trajectory type, in keyframe-id order, stamps in seconds, scaled.
TEST(KeyframePoseStore, ExportsATrajectoryByKeyframeId) {
  KeyframePoseStore store;
  for (const std::int64_t id : {4, 2}) {
    KeyframePose e;
    e.keyframe_id = id;
    e.stamp_ns = 1'000'000'000 + id * 250'000'000;
    e.T_W_C.linear() = Eigen::AngleAxisd(0.1 * id, Eigen::Vector3d::UnitZ()).toRotationMatrix();
    e.T_W_C.translation() = Eigen::Vector3d(id, -1.0, 0.5);
    store.set(e);
  }
  const Trajectory trajectory = store.toTrajectory(2.0);
  ASSERT_EQ(trajectory.size(), 2u);
  EXPECT_DOUBLE_EQ(trajectory[0].stamp_s, 1.5);
  EXPECT_DOUBLE_EQ(trajectory[1].stamp_s, 2.0);
  EXPECT_TRUE(trajectory[0].T_W_C.translation().isApprox(Eigen::Vector3d(4.0, -2.0, 1.0)));
  EXPECT_TRUE(trajectory[1].T_W_C.linear().isApprox(store.find(4)->T_W_C.linear()));
  EXPECT_TRUE(KeyframePoseStore().toTrajectory().empty());
}

}  // namespace
}  // namespace carve::stream
