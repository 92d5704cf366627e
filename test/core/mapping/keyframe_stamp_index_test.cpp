#include "carve_ros/core/mapping/keyframe_stamp_index.h"

#include <gtest/gtest.h>

#include <cmath>

#include "carve_ros/core/mapping/octomap_mapper.h"
#include "synthetic_room.h"

namespace carve::mapping {
namespace {

KeyframePoseCorrection correctionOf(const std::vector<std::int64_t>& stamps) {
  KeyframePoseCorrection c;
  for (std::int64_t s : stamps) {
    c.stamps_ns.push_back(s);
    c.T_M_C.push_back(Eigen::Isometry3d(Eigen::Translation3d(0.001 * s, 0, 0)));
  }
  return c;
}

TEST(KeyframeStampIndex, ResolvesKnownStampsAndCountsUnknownOnes) {
  KeyframeStampIndex index;
  index.add(100, 0);
  index.add(200, 1);
  index.add(300, 2);
  EXPECT_EQ(index.size(), 3u);
  EXPECT_EQ(index.find(200), KeyframeId{1});
  EXPECT_FALSE(index.find(250).has_value());
  const auto r = index.resolve(correctionOf({300, 250, 100, 999}));
  EXPECT_EQ(r.unknown, 2u);
  ASSERT_EQ(r.T_W_C_by_id.size(), 2u);
  EXPECT_DOUBLE_EQ(r.T_W_C_by_id.at(2).translation().x(), 0.3);
  EXPECT_DOUBLE_EQ(r.T_W_C_by_id.at(0).translation().x(), 0.1);
  index.clear();
  EXPECT_EQ(index.size(), 0u);
  EXPECT_EQ(index.resolve(correctionOf({100})).unknown, 1u);
}

TEST(KeyframeStampIndex, KeepNewestForgetsTheOldest) {
  KeyframeStampIndex index;
  for (int i = 0; i < 10; ++i) index.add(1000 + i, i);
  index.keepNewest(10);
  EXPECT_EQ(index.size(), 10u);
  index.keepNewest(4);
  EXPECT_EQ(index.size(), 4u);
  for (int i = 0; i < 6; ++i) EXPECT_FALSE(index.find(1000 + i).has_value()) << i;
  for (int i = 6; i < 10; ++i) EXPECT_EQ(index.find(1000 + i), KeyframeId{i});
}

TEST(KeyframeStampIndex, AStampSeenAgainNamesTheNewerKeyframe) {
  KeyframeStampIndex index;
  index.add(100, 0);
  index.add(200, 1);
  index.add(100, 2);  // a replayed bag into a kept map
  EXPECT_EQ(index.find(100), KeyframeId{2});
  index.keepNewest(2);  // forgets id 0, not the stamp's newer id 2
  EXPECT_EQ(index.find(100), KeyframeId{2});
  index.keepNewest(1);
  EXPECT_FALSE(index.find(200).has_value());
  EXPECT_EQ(index.find(100), KeyframeId{2});
}

TEST(KeyframeStampIndex, HoldsPosesOfCloudsStillOnTheirWay) {
  KeyframeStampIndex index;
  index.add(100, 0);
  index.add(200, 1);
  // 150 is older than the last keyframe (never coming), 200 is held already, 300 and 400 are
  // newer: their clouds may still be waiting for TF.
  EXPECT_EQ(index.holdLatePoses(correctionOf({150, 200, 300, 400})), 2u);
  EXPECT_EQ(index.latePoses(), 2u);
  EXPECT_FALSE(index.takeLatePose(250).has_value());  // a cloud the correction did not name
  EXPECT_EQ(index.latePoses(), 2u);
  const auto late = index.takeLatePose(400);  // 300 came without its pose: forgotten too
  ASSERT_TRUE(late.has_value());
  EXPECT_DOUBLE_EQ(late->translation().x(), 0.4);
  EXPECT_EQ(index.latePoses(), 0u);
  EXPECT_FALSE(index.takeLatePose(300).has_value());
  // Bounded: the newest kMaxLatePoses stamps are kept.
  std::vector<std::int64_t> many;
  for (std::size_t i = 0; i < KeyframeStampIndex::kMaxLatePoses + 10; ++i)
    many.push_back(static_cast<std::int64_t>(1000 + i));
  index.holdLatePoses(correctionOf(many));
  EXPECT_EQ(index.latePoses(), KeyframeStampIndex::kMaxLatePoses);
  EXPECT_FALSE(index.takeLatePose(1009).has_value());
  EXPECT_TRUE(index.takeLatePose(1010).has_value());
  index.clear();
  EXPECT_EQ(index.latePoses(), 0u);
}

// What the nodelet relies on: kept beside a mapper whose store drops keyframes for its byte
// budget, keepNewest(numKeyframes()) leaves exactly the stored keyframes in the index, so a
// correction never hands updatePoses an id it ignores, and a dropped keyframe's stamp is unknown.
TEST(KeyframeStampIndex, FollowsTheMapperStoreUnderAByteBudget) {
  using test::SyntheticRoom;
  SyntheticRoom room;
  std::vector<Eigen::Isometry3d> poses;
  std::vector<PointCloud> clouds;
  for (int i = 0; i < 24; ++i) {
    const double a = 2.0 * M_PI * i / 24;
    poses.push_back(SyntheticRoom::lookAt({0.3 * std::cos(a), 0.3 * std::sin(a), 1.2},
                                          {std::cos(a + 0.3), std::sin(a + 0.3), -0.4}));
    clouds.push_back(room.render(poses.back(), 60, 45, 40.0));
  }
  OctomapMapper::Config config;
  std::size_t one = 0;
  {
    OctomapMapper probe(config);
    probe.insertKeyframe(0, clouds[0], poses[0]);
    one = probe.storeMemoryBytes();
  }
  config.store.max_bytes = 5 * one;
  OctomapMapper mapper(config);
  KeyframeStampIndex index;
  const auto stamp = [](std::size_t i) { return static_cast<std::int64_t>(1000000 * (i + 1)); };
  for (std::size_t i = 0; i < poses.size(); ++i) {
    const KeyframeId id = static_cast<KeyframeId>(100 + i);
    mapper.insertKeyframe(id, clouds[i], poses[i]);
    index.add(stamp(i), id);
    index.keepNewest(mapper.numKeyframes());
    EXPECT_EQ(index.size(), mapper.numKeyframes());
  }
  ASSERT_GT(mapper.storeStats().store.dropped, 0u);
  KeyframePoseCorrection loop;  // every keyframe moved a little, as a loop closure does
  for (std::size_t i = 0; i < poses.size(); ++i) {
    loop.stamps_ns.push_back(stamp(i));
    loop.T_M_C.push_back(Eigen::Translation3d(0.02, -0.01, 0.0) * poses[i]);
  }
  const auto resolved = index.resolve(loop);
  EXPECT_EQ(resolved.T_W_C_by_id.size(), mapper.numKeyframes());
  EXPECT_EQ(resolved.unknown, mapper.storeStats().store.dropped);
  EXPECT_EQ(mapper.updatePoses(resolved.T_W_C_by_id), 0u);  // none ignored: all stored
  EXPECT_EQ(mapper.storeStats().ignored_pose_updates, 0u);
  mapper.waitForRebuild();
  EXPECT_EQ(mapper.rebuildsCompleted(), 1u);
}

}  // namespace
}  // namespace carve::mapping
