#include "carve_ros/core/loop/loop_closer.h"

#include <gtest/gtest.h>

#include <cmath>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include <opencv2/imgproc.hpp>

#include "carve_ros/core/common/error.h"
#include "carve_ros/core/dataset/dataset.h"
#include "carve_ros/core/loop/keyframe_store.h"
#include "carve_ros/core/stream/ground_truth_engine.h"
#include "carve_ros/core/stream/pipeline.h"

namespace carve::loop {
namespace {

constexpr char kCorruption[] =
    "depth=0.02,trans=0.01,rot=0.5,fov=0.03,drift_rot=0.5,drift_scale=0.02,seed=1";

// Delegates to the ground-truth engine but fails every loop window (frames from two places: a
// jump of more than a lap's tenth in the sequence index), as a network out of memory would.
class FailingLoopEngine : public stream::WindowEngine {
 public:
  explicit FailingLoopEngine(stream::WindowEngine& inner) : inner_(inner) {}
  engine::WindowPrediction predict(const std::vector<Frame>& frames) override {
    for (std::size_t i = 1; i < frames.size(); ++i)
      if (frames[i].index - frames[i - 1].index > 20) throw Error("out of memory (test)");
    return inner_.predict(frames);
  }
  std::string name() const override { return "failing"; }

 private:
  stream::WindowEngine& inner_;
};

struct LoopRun {
  std::vector<LoopEvent> events;
  std::map<std::int64_t, Eigen::Isometry3d> gt;  // keyframe id -> ground-truth pose
  std::map<std::int64_t, Eigen::Isometry3d> emitted;
  std::map<std::int64_t, std::int64_t> index;  // keyframe id -> frame index
  std::unique_ptr<LoopCloser> closer;
  std::unique_ptr<stream::GroundTruthEngine> engine;
  std::unique_ptr<FailingLoopEngine> failing;
};

// The built-in room through Pipeline + LoopCloser, as the offline tool and the nodelet drive them.
LoopRun runSim(const std::string& spec, bool fail_loops, const LoopClosureConfig& loop_config) {
  LoopRun run;
  stream::GroundTruthEngine::Config gt_config;
  gt_config.corruption = stream::GroundTruthEngine::Corruption::parse(kCorruption);
  run.engine = std::make_unique<stream::GroundTruthEngine>(gt_config);
  stream::WindowEngine* engine = run.engine.get();
  if (fail_loops) {
    run.failing = std::make_unique<FailingLoopEngine>(*run.engine);
    engine = run.failing.get();
  }
  stream::PipelineConfig config;
  stream::Pipeline pipeline(config, *engine);
  run.closer = std::make_unique<LoopCloser>(loop_config, *engine);
  const auto dataset = dataset::openDataset(spec);
  auto feed = [&](const std::vector<stream::WindowResult>& results) {
    for (const auto& w : results) {
      for (const auto& f : w.frames) {
        run.gt[f.keyframe_id] = *f.source.ground_truth.T_W_C;
        run.emitted[f.keyframe_id] = f.T_W_C;
        run.index[f.keyframe_id] = f.index;
      }
      for (auto& e : run.closer->addWindow(w)) run.events.push_back(std::move(e));
    }
  };
  for (std::size_t i = 0; i < dataset->size(); ++i) feed(pipeline.push(dataset->frame(i)));
  feed(pipeline.flush());
  return run;
}

LoopRun runSim(const std::string& spec, bool fail_loops = false) {
  static const LoopClosureConfig defaults;
  return runSim(spec, fail_loops, defaults);
}

// An accepted loop of the orbit joins the same place: the test (0.5 m, 30 degrees) holds
// on the offline tool's keyframes (test/tools/loop_closure_test.sh); with this keyframe gate one
// loop in the 3.4 m room joins views 0.53 m apart, 0.12 of its depth: a true overlap, measured
// right. Its newer keyframe is on the second turn (the first ends at ~frame 190).
void expectTrueSecondTurnLoop(const LoopRun& run, const LoopEvent& e) {
  const Eigen::Isometry3d& a = run.gt.at(e.keyframe_a);
  const Eigen::Isometry3d& b = run.gt.at(e.keyframe_b);
  EXPECT_LE((a.translation() - b.translation()).norm(), 0.6) << e.keyframe_a << "-" << e.keyframe_b;
  const double view = std::acos(std::clamp(a.linear().col(2).dot(b.linear().col(2)), -1.0, 1.0));
  EXPECT_LE(view * 180.0 / M_PI, 30.0) << e.keyframe_a << "-" << e.keyframe_b;
  EXPECT_GE(run.index.at(e.keyframe_b), 180);
}

int accepted(const LoopRun& run) {
  int n = 0;
  for (const auto& e : run.events) n += e.accepted ? 1 : 0;
  return n;
}

// --- KeyframeStore ----------------------------------------------------------------------------

geometry::PinholeCamera camera(int width, int height) {
  return {0.8 * width, 0.8 * width, 0.5 * (width - 1), 0.5 * (height - 1), width, height};
}

stream::FrameOutput output(std::int64_t id, int width = 64, int height = 48) {
  stream::FrameOutput out;
  out.keyframe_id = id;
  out.stamp_ns = id * 100000000;
  out.name = "frame " + std::to_string(id);
  out.camera = camera(width, height);
  out.camera_network = camera(width, height);
  out.depth = cv::Mat(height, width, CV_32FC1);
  for (int v = 0; v < height; ++v)
    for (int u = 0; u < width; ++u) out.depth.at<float>(v, u) = 1.0f + 0.01f * u + 0.02f * v;
  out.confidence = cv::Mat(height, width, CV_32FC1, cv::Scalar(5.0f));
  out.source.rgb = cv::Mat(height, width, CV_8UC3);
  for (int v = 0; v < height; ++v)
    for (int u = 0; u < width; ++u)
      out.source.rgb.at<cv::Vec3b>(v, u) =
          cv::Vec3b(128 + 100 * std::sin(0.3 * u + id), 128 + 100 * std::cos(0.2 * v),
                    128 + 60 * std::sin(0.1 * (u + v)));
  out.source.stamp_ns = out.stamp_ns;
  out.source.ground_truth.depth_m = out.depth.clone();
  out.T_W_C.translation() = Eigen::Vector3d(0.1 * id, 0, 0);
  return out;
}

TEST(KeyframeStore, HalfGridRaysAreTheNetworkGridsEverySecondPixel) {
  const geometry::PinholeCamera network = camera(518, 392);
  const geometry::PinholeCamera half = halfGridCamera(network);
  EXPECT_EQ(half.width, 259);
  EXPECT_EQ(half.height, 196);
  for (const auto& [u, v] : {std::pair{0, 0}, {100, 50}, {258, 195}})
    EXPECT_LT((half.ray(u, v) - network.ray(2 * u, 2 * v)).norm(), 1e-12);
  const stream::FrameOutput out = output(0, 518, 392);
  const cv::Mat picked = halfGrid(out.depth);
  const cv::Mat resampled = resampleToCamera(out.depth, out.camera, half);
  ASSERT_EQ(picked.size(), resampled.size());
  EXPECT_EQ(cv::norm(picked, resampled, cv::NORM_INF), 0.0);
  EXPECT_FLOAT_EQ(picked.at<float>(10, 20), out.depth.at<float>(20, 40));
}

TEST(KeyframeStore, ResamplingOntoALargerGridLeavesTheOutsideInvalid) {
  const geometry::PinholeCamera small = camera(64, 48);
  geometry::PinholeCamera wide = small;
  wide.width = 96;  // same focal length, wider: its outer columns see what `small` does not
  wide.cx += 16;
  const cv::Mat depth(48, 64, CV_32FC1, cv::Scalar(2.0f));
  const cv::Mat out = resampleToCamera(depth, small, wide);
  EXPECT_TRUE(std::isnan(out.at<float>(24, 0)));
  EXPECT_FLOAT_EQ(out.at<float>(24, 48), 2.0f);
  EXPECT_THROW(resampleToCamera(depth, wide, small), Error);  // size != its camera
}

TEST(KeyframeStore, KeepsTheNewestAndGivesBackImagesAndAnchors) {
  KeyframeStoreConfig config;
  config.max_keyframes = 3;
  KeyframeStore store(config);
  for (int id = 0; id < 5; ++id) store.add(output(id), 0);
  EXPECT_EQ(store.size(), 3u);
  EXPECT_EQ(store.find(1), nullptr);
  ASSERT_NE(store.find(4), nullptr);
  EXPECT_EQ(store.idsBetween(0, 10, 0), (std::vector<std::int64_t>{2, 3, 4}));
  EXPECT_TRUE(store.idsBetween(0, 10, 1).empty());

  const stream::FrameOutput original = output(4);
  const Frame frame = store.frame(*store.find(4));
  ASSERT_EQ(frame.rgb.size(), original.source.rgb.size());
  EXPECT_LT(cv::norm(frame.rgb, original.source.rgb, cv::NORM_L1) / (3 * frame.rgb.total()), 3.0);
  EXPECT_LT(cv::norm(frame.ground_truth.depth_m, original.depth, cv::NORM_INF), 1e-3);  // mm
  const stream::AnchorFrame anchor = KeyframeStore::anchor(*store.find(4));
  EXPECT_EQ(anchor.keyframe_id, 4);
  EXPECT_EQ(anchor.depth.size(), cv::Size(32, 24));
  EXPECT_NEAR(anchor.depth.at<float>(3, 5), original.depth.at<float>(6, 10), 2e-3);  // fp16
  EXPECT_TRUE(anchor.T_W_C.isApprox(original.T_W_C));
  EXPECT_GT(store.memoryBytes(), 0u);
}

TEST(KeyframeStore, RefusesOldIdsAndOutputsWithoutTheirImage) {
  KeyframeStore store;
  store.add(output(5), 0);
  EXPECT_THROW(store.add(output(5), 0), Error);
  stream::FrameOutput no_image = output(6);
  no_image.source.rgb = cv::Mat();
  try {
    store.add(no_image, 0);
    FAIL() << "expected carve::Error";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("frame 6"), std::string::npos) << e.what();
  }
}

// --- LoopCloser -------------------------------------------------------------------------------

TEST(LoopCloser, ConfigNamesTheBadField) {
  const LoopClosureConfig defaults;
  EXPECT_TRUE(defaults.validate().empty());
  LoopClosureConfig config = defaults;
  config.side_keyframes = 9;  // the two sides would overlap within the keyframe gap
  EXPECT_NE(config.validate().find("side_keyframes"), std::string::npos);
  config = defaults;
  config.max_baseline_depth = 0.0;
  EXPECT_NE(config.validate().find("max_baseline_depth"), std::string::npos);
  config = defaults;
  config.min_depth_agreement = 1.5;
  EXPECT_NE(config.validate().find("min_depth_agreement"), std::string::npos);
  config = defaults;
  config.depth_agreement.tolerance = 0.0;
  EXPECT_NE(config.validate().find("depth_agreement.tolerance"), std::string::npos);
  config = defaults;
  config.max_proximity_checks = 0;
  EXPECT_NE(config.validate().find("max_proximity_checks must be >= 1, got 0"), std::string::npos);
}

TEST(LoopCloser, ClosesTheOrbitsSecondTurnWithTrueLoopsAndPullsItBack) {
  const LoopRun run = runSim("sim:frames=300,width=320,height=240,fps=10,path=orbit");
  ASSERT_GE(accepted(run), 3);
  double largest_correction = 0.0;
  for (const auto& e : run.events) {
    if (!e.accepted) continue;
    expectTrueSecondTurnLoop(run, e);
    EXPECT_GT(e.graph_edges, e.graph_nodes - 1);
    largest_correction = std::max(largest_correction, e.correction_m);
  }
  EXPECT_GT(largest_correction, 0.0);
  // The newest keyframe, back at the start, relative to the first one (the chain frame): the
  // correction takes it closer to the truth (chain units to metres by the path's own extent).
  const std::int64_t last = run.emitted.rbegin()->first;
  double gt_extent = 0.0, est_extent = 0.0;
  for (const auto& [id, T] : run.gt) {
    gt_extent += (run.gt.at(0).inverse() * T).translation().norm();
    est_extent += (run.emitted.at(0).inverse() * run.emitted.at(id)).translation().norm();
  }
  const double scale = gt_extent / est_extent;
  const Eigen::Vector3d truth = (run.gt.at(0).inverse() * run.gt.at(last)).translation();
  const Eigen::Vector3d before =
      scale * (run.emitted.at(0).inverse() * run.emitted.at(last)).translation();
  const Eigen::Vector3d after =
      scale *
      (run.closer->correctedPose(0)->inverse() * *run.closer->correctedPose(last)).translation();
  EXPECT_LT((after - truth).norm(), (before - truth).norm());
  EXPECT_EQ(run.closer->correctedPoses().size(), run.emitted.size());
}

TEST(LoopCloser, ClosesByProximityWhereTheImagesProposeNothing) {
  // Images that never propose (no descriptor correlates to 0.999): only the corrected trajectory
  // and the keyframes' depth can find and verify the second turn's revisits.
  LoopClosureConfig blind;
  blind.revisit.min_similarity = 0.999;
  const std::string orbit = "sim:frames=300,width=320,height=240,fps=10,path=orbit";
  const LoopRun run = runSim(orbit, false, blind);
  ASSERT_GE(accepted(run), 3);
  EXPECT_EQ(run.closer->stats().proximity_revisits, run.closer->stats().revisits);
  for (const auto& e : run.events) {
    if (!e.accepted) continue;
    EXPECT_TRUE(e.by_proximity);
    EXPECT_GE(e.depth_agreement, blind.min_depth_agreement);
    expectTrueSecondTurnLoop(run, e);
  }
  // Switched off, the same blind images close nothing.
  blind.proximity_candidates = false;
  EXPECT_EQ(accepted(runSim(orbit, false, blind)), 0);
}

TEST(LoopCloser, TestsAtMostMaxProximityChecksNearKeyframesPerKeyframe) {
  // The blind orbit's second turn passes near many first-turn keyframes. With a covisibility no
  // view reaches, none passes: uncapped, every keyframe tests all of them (a depth reprojection
  // each); capped, at most max_proximity_checks.
  LoopClosureConfig blind;
  blind.revisit.min_similarity = 0.999;
  blind.min_covisible = 1.0;
  const std::string orbit = "sim:frames=300,width=160,height=120,fps=10,path=orbit";
  blind.max_proximity_checks = 1000000;
  const LoopRun uncapped = runSim(orbit, false, blind);
  blind.max_proximity_checks = 2;
  const LoopRun capped = runSim(orbit, false, blind);
  const LoopClosureStats& u = uncapped.closer->stats();
  const LoopClosureStats& c = capped.closer->stats();
  std::printf("covisibility tests: uncapped %llu, capped at 2 per keyframe %llu (%llu keyframes)\n",
              static_cast<unsigned long long>(u.proximity_checks),
              static_cast<unsigned long long>(c.proximity_checks),
              static_cast<unsigned long long>(c.keyframes));
  ASSERT_EQ(u.keyframes, c.keyframes);
  EXPECT_GT(u.proximity_checks, 2 * c.proximity_checks);  // the case the cap is for
  EXPECT_LE(c.proximity_checks, 2 * c.keyframes);
  EXPECT_GT(c.proximity_checks, c.keyframes / 4);  // capped, not switched off
  EXPECT_EQ(accepted(uncapped), 0);
}

TEST(LoopCloser, AStraightLineNeverCloses) {
  const LoopRun run = runSim("sim:frames=200,width=320,height=240,path=line");
  EXPECT_EQ(accepted(run), 0);
  EXPECT_GT(run.closer->stats().keyframes, 20u);
}

TEST(LoopCloser, LeavesOutKeyframesOlderThanTheLastOneTaken) {
  stream::GroundTruthEngine engine(stream::GroundTruthEngine::Config{});
  const LoopClosureConfig loop_config;
  LoopCloser closer(loop_config, engine);
  stream::WindowResult first, late;
  for (int id : {0, 1, 2}) first.frames.push_back(output(id, 160, 120));
  late.frames.push_back(output(3, 160, 120));
  late.frames.back().stamp_ns = first.frames[1].stamp_ns;  // released late, after keyframe 2
  late.frames.push_back(output(4, 160, 120));
  EXPECT_NO_THROW(closer.addWindow(first));
  EXPECT_NO_THROW(closer.addWindow(late));
  EXPECT_EQ(closer.stats().out_of_order, 1u);
  EXPECT_EQ(closer.stats().keyframes, 4u);
  EXPECT_TRUE(closer.correctedPose(4).has_value());
  EXPECT_FALSE(closer.correctedPose(3).has_value());
}

TEST(LoopCloser, AnEngineFailureInALoopWindowIsARejectedLoop) {
  const LoopRun run = runSim("sim:frames=300,width=320,height=240,fps=10,path=orbit", true);
  ASSERT_FALSE(run.events.empty());
  for (const auto& e : run.events) {
    EXPECT_FALSE(e.accepted);
    EXPECT_NE(e.reason.find("out of memory (test)"), std::string::npos) << e.reason;
  }
  EXPECT_EQ(run.closer->stats().rejected, run.events.size());
  EXPECT_EQ(run.closer->stats().accepted, 0u);
  // The chain goes on: every keyframe still came out and entered the graph.
  EXPECT_GT(run.emitted.size(), 50u);
  EXPECT_EQ(run.closer->stats().keyframes, run.emitted.size());
}

}  // namespace
}  // namespace carve::loop
