#include "carve_ros/core/loop/map_builder.h"

#include <gtest/gtest.h>

#include <cmath>
#include <functional>
#include <map>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "carve_ros/core/common/error.h"
#include "carve_ros/core/dataset/dataset.h"
#include "carve_ros/core/geometry/rotation.h"
#include "carve_ros/core/stream/ground_truth_engine.h"
#include "carve_ros/core/stream/pipeline.h"

namespace carve::loop {
namespace {

constexpr char kCorruption[] = "depth=0.02,trans=0.01,rot=0.5,fov=0.03,seed=1";

double angleDeg(const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
  return std::acos(std::clamp(a.normalized().dot(b.normalized()), -1.0, 1.0)) * 180.0 / M_PI;
}

// The built-in room through Pipeline + MapBuilder, as the offline tool and the nodelet drive
// them; `check` sees every window's update with the poses published for it.
struct MapRun {
  std::unique_ptr<stream::GroundTruthEngine> engine;
  std::unique_ptr<MapBuilder> map;
  std::map<std::int64_t, Eigen::Isometry3d> gt, published;
  std::vector<MapCorrectionEvent> corrections;
};

using Check = std::function<void(const MapBuilder&, const MapBuilder::Update&,
                                 const std::map<std::int64_t, Eigen::Isometry3d>& before)>;

MapRun run(const std::string& spec, const MapBuilderConfig& config, const Check& check = {},
           const std::optional<Eigen::Vector3d>& imu_up = std::nullopt) {
  MapRun r;
  stream::GroundTruthEngine::Config gt_config;
  gt_config.corruption = stream::GroundTruthEngine::Corruption::parse(kCorruption);
  r.engine = std::make_unique<stream::GroundTruthEngine>(gt_config);
  stream::Pipeline pipeline(stream::PipelineConfig(), *r.engine);
  r.map = std::make_unique<MapBuilder>(config, *r.engine);
  const auto dataset = dataset::openDataset(spec);
  auto feed = [&](const std::vector<stream::WindowResult>& results) {
    for (const auto& w : results) {
      r.map->anchor(w, std::nullopt, imu_up);
      for (const auto& f : w.frames) {
        r.gt[f.keyframe_id] = *f.source.ground_truth.T_W_C;
        r.published[f.keyframe_id] = r.map->mapPose(f);
      }
      // Every keyframe where it is before the window's update: this window's as just published.
      std::map<std::int64_t, Eigen::Isometry3d> before;
      for (const MapKeyframe& k : r.map->keyframes()) before[k.keyframe_id] = k.T_map_C;
      for (const auto& f : w.frames) before[f.keyframe_id] = r.published[f.keyframe_id];
      const MapBuilder::Update update = r.map->addWindow(w);
      if (check) check(*r.map, update, before);
      for (const auto& c : update.corrections) r.corrections.push_back(c);
    }
  };
  for (std::size_t i = 0; i < dataset->size(); ++i) feed(pipeline.push(dataset->frame(i)));
  feed(pipeline.flush());
  return r;
}

// The map's up in the ground truth's frame (z up), through the cameras' orientations.
double upErrorDeg(const MapRun& r) {
  Eigen::Matrix3d sum = Eigen::Matrix3d::Zero();
  for (const MapKeyframe& k : r.map->keyframes())
    sum += r.gt.at(k.keyframe_id).linear() * k.T_map_C.linear().transpose();
  return angleDeg(geometry::nearestRotation(sum) * Eigen::Vector3d::UnitZ(),
                  Eigen::Vector3d::UnitZ());
}

MapBuilderConfig eagerLevelling() {
  MapBuilderConfig config;
  config.loop_closure = false;
  config.level.relevel_threshold_deg = 0.2;  // the anchor's own error is a few tenths
  return config;
}

constexpr char kTiltedRoom[] = "sim:frames=200,width=160,height=120,tilt_deg=25,roll_deg=8";

TEST(MapBuilder, ConfigNamesTheBadField) {
  stream::GroundTruthEngine engine{stream::GroundTruthEngine::Config()};
  MapBuilderConfig config;
  config.max_keyframes = 0;
  try {
    MapBuilder map(config, engine);
    FAIL() << "a config without keyframes was accepted";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("max_keyframes"), std::string::npos) << e.what();
  }
  config = MapBuilderConfig();
  config.level.search_cap_deg = -1.0;
  EXPECT_THROW(MapBuilder(config, engine), Error);
}

TEST(MapBuilder, PublishesTheAnchoredChainUntilACorrection) {
  MapBuilderConfig config;
  config.loop_closure = false;
  config.relevel = false;
  const MapRun r = run(kTiltedRoom, config);
  ASSERT_GT(r.published.size(), 20u);
  EXPECT_TRUE(r.corrections.empty());
  EXPECT_TRUE(r.map->levelRotation().isIdentity());
  // Nothing corrected: every keyframe stays where it was published.
  for (const MapKeyframe& k : r.map->keyframes())
    EXPECT_TRUE(k.T_map_C.isApprox(r.published.at(k.keyframe_id), 1e-12)) << k.keyframe_id;
  EXPECT_EQ(r.map->loopCloser(), nullptr);
}

TEST(MapBuilder, ReLevelsThePastAndTheFutureThroughOneCorrection) {
  int levels = 0;
  const MapRun r =
      run(kTiltedRoom, eagerLevelling(),
          [&](const MapBuilder&, const MapBuilder::Update& update,
              const std::map<std::int64_t, Eigen::Isometry3d>& before) {
            for (const MapCorrectionEvent& c : update.corrections) {
              ASSERT_EQ(c.kind, MapCorrectionEvent::Kind::kLevel);
              ++levels;
              EXPECT_GT(c.level_deg, 0.2);
              EXPECT_GE(c.supporting_keyframes, 5);
              ASSERT_FALSE(c.keyframes.empty());
              // One rotation of the whole map about its origin, by the angle reported.
              const MapKeyframe* k0 = nullptr;
              for (const MapKeyframe& k : c.keyframes)
                if (!k0 && before.count(k.keyframe_id)) k0 = &k;
              ASSERT_NE(k0, nullptr);
              const Eigen::Matrix3d R =
                  k0->T_map_C.linear() * before.at(k0->keyframe_id).linear().transpose();
              EXPECT_NEAR(Eigen::AngleAxisd(R).angle() * 180.0 / M_PI, c.level_deg, 0.05);
              for (const MapKeyframe& k : c.keyframes) {
                Eigen::Isometry3d moved = Eigen::Isometry3d::Identity();
                moved.linear() = R;
                ASSERT_TRUE(before.count(k.keyframe_id)) << k.keyframe_id;
                EXPECT_TRUE(k.T_map_C.isApprox(moved * before.at(k.keyframe_id), 1e-9))
                    << k.keyframe_id;
              }
            }
          });
  ASSERT_GE(levels, 1);
  EXPECT_FALSE(r.map->levelRotation().isIdentity());
  // The map ends levelled: within a degree of the room's up.
  EXPECT_LT(upErrorDeg(r), 1.0);
}

TEST(MapBuilder, AnAccelerometersUpIsNeverReLevelled) {
  // The room's true up in the first camera: the accelerometer's, exactly.
  const auto dataset = dataset::openDataset(kTiltedRoom);
  const Eigen::Isometry3d T_W_C0 = *dataset->frame(0).ground_truth.T_W_C;
  const MapRun r = run(kTiltedRoom, eagerLevelling(), {},
                       Eigen::Vector3d(T_W_C0.linear().transpose() * Eigen::Vector3d::UnitZ()));
  EXPECT_EQ(r.map->mapAnchor().upSource(), "imu");
  EXPECT_TRUE(r.corrections.empty());
  EXPECT_EQ(r.map->upEstimator(), nullptr);
}

TEST(MapBuilder, LoopCorrectionsRePoseTheGraphsKeyframesInTheMapFrame) {
  MapBuilderConfig config;
  config.relevel = false;
  int loops = 0;
  const MapRun r = run("sim:frames=300,width=320,height=240,fps=10,path=orbit", config,
                       [&](const MapBuilder& map, const MapBuilder::Update& update,
                           const std::map<std::int64_t, Eigen::Isometry3d>&) {
                         int accepted = 0;
                         for (const LoopEvent& e : update.loops) accepted += e.accepted ? 1 : 0;
                         ASSERT_EQ(static_cast<int>(update.corrections.size()), accepted);
                         if (update.corrections.empty()) return;
                         loops += accepted;
                         // Every correction carries the poses after the last solve: what
                         // keyframes() says now.
                         std::map<std::int64_t, Eigen::Isometry3d> now;
                         for (const MapKeyframe& k : map.keyframes())
                           now[k.keyframe_id] = k.T_map_C;
                         for (const MapKeyframe& k : update.corrections.back().keyframes)
                           EXPECT_TRUE(k.T_map_C.isApprox(now.at(k.keyframe_id), 1e-9))
                               << k.keyframe_id;
                       });
  EXPECT_GE(loops, 3);
  ASSERT_NE(r.map->loopCloser(), nullptr);
  // The newest keyframe follows the loop closer's latest correction.
  const std::int64_t last = r.published.rbegin()->first;
  const auto corrected = r.map->loopCloser()->correctedPose(last);
  ASSERT_TRUE(corrected);
  EXPECT_TRUE(
      (r.map->mapAnchor().T_map_chain() * *corrected).isApprox(r.map->keyframes().back().T_map_C));
}

TEST(MapBuilder, ResetForgetsTheMapAndKeepsItsMemoryBounded) {
  MapBuilderConfig config = eagerLevelling();
  config.max_keyframes = 10;
  MapRun r = run(kTiltedRoom, config);
  EXPECT_EQ(r.map->keyframes().size(), 10u);
  EXPECT_TRUE(r.map->mapAnchor().anchored());
  r.map->reset();
  EXPECT_TRUE(r.map->keyframes().empty());
  EXPECT_FALSE(r.map->mapAnchor().anchored());
  EXPECT_TRUE(r.map->levelRotation().isIdentity());
}

}  // namespace
}  // namespace carve::loop
