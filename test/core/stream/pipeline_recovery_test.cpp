// Recovery after consecutive rejected windows, segments, reset and the bounded trajectory.
#include <algorithm>
#include <cmath>
#include <iostream>
#include <limits>
#include <map>
#include <optional>
#include <set>

#include <gtest/gtest.h>

#include "ate.h"
#include "carve_ros/core/common/error.h"
#include "carve_ros/core/stream/map_alignment.h"
#include "carve_ros/core/stream/pipeline.h"
#include "synthetic_scene.h"

namespace carve::stream {
namespace {

using testing::Corruption;
using testing::SyntheticEngine;
using testing::SyntheticScene;

enum class Fault { kThrow, kInvalidPose, kGarbageDepth };

std::string faultName(Fault fault) {
  switch (fault) {
    case Fault::kThrow:
      return "throw";
    case Fault::kInvalidPose:
      return "invalid_pose";
    case Fault::kGarbageDepth:
      return "garbage_depth";
  }
  return "?";
}

// The synthetic engine, failing for engine calls [bad_begin, bad_end) (a covered lens: one call
// per window) the way `fault` says. It also cannot relate frames further apart than
// `max_span` source frames (a whip-pan: the shared frames no longer overlap the view), and then
// returns garbage depth, so a chain stuck on stale shared frames never aligns again.
class FaultyEngine : public WindowEngine {
 public:
  FaultyEngine(const SyntheticScene& scene, Fault fault, int bad_begin, int bad_end,
               int max_span = 12)
      : inner_(scene, cleanCorruption(), 5),
        fault_(fault),
        bad_begin_(bad_begin),
        bad_end_(bad_end),
        max_span_(max_span) {}

  engine::WindowPrediction predict(const std::vector<Frame>& frames) override {
    const int call = calls_++;
    engine::WindowPrediction pred = inner_.predict(frames);
    const bool bad = call >= bad_begin_ && call < bad_end_;
    const bool stale = max_span_ > 0 && frames.back().index - frames.front().index > max_span_;
    if (bad && fault_ == Fault::kThrow) throw Error("camera covered");
    if (bad && fault_ == Fault::kInvalidPose) {
      pred.frames.back().T_C_W(0, 3) = std::numeric_limits<double>::quiet_NaN();
    }
    if ((bad && fault_ == Fault::kGarbageDepth) || stale) {
      cv::RNG rng(call + 1);
      for (auto& f : pred.frames) rng.fill(f.depth, cv::RNG::UNIFORM, 0.1, 10.0);
    }
    return pred;
  }
  std::string name() const override { return "faulty"; }

  // No random Sim(3) per window: window scales then differ only by the network-style
  // normalisation (mean depth), which bounds how far a restarted chain's scale can be off.
  static Corruption cleanCorruption() {
    Corruption c;
    c.random_sim3 = false;
    return c;
  }

 private:
  SyntheticEngine inner_;
  Fault fault_;
  int bad_begin_;
  int bad_end_;
  int max_span_;
  int calls_ = 0;
};

PipelineConfig smallConfig() {
  PipelineConfig config;
  config.keyframes.min_disparity_px = 0.0;  // every frame is a keyframe
  config.windows = {8, 3};                  // 5 new frames per window
  config.output.confidence_threshold = 0.0;
  config.alignment.pixel_stride = 2;
  return config;
}

struct StreamRun {
  std::vector<WindowResult> results;
  std::vector<FrameOutput> outputs;
  std::map<int, int> segment_of_window;  // window id -> segment (accepted windows)
};

StreamRun runAll(Pipeline& pipeline, const SyntheticScene& scene, int begin, int end) {
  StreamRun run;
  const auto take = [&run](std::vector<WindowResult> rs) {
    for (auto& r : rs) {
      if (!r.rejected && r.window_id >= 0) run.segment_of_window[r.window_id] = r.segment;
      for (auto& f : r.frames) run.outputs.push_back(f);
      run.results.push_back(std::move(r));
    }
  };
  for (int k = begin; k < end; ++k) take(pipeline.push(scene.frame(k)));
  take(pipeline.flush());
  return run;
}

struct RecoveryCase {
  Fault fault;
  int bad_windows;  // engine calls [3, 3 + bad_windows) fail
  OverlapPolicy policy;
};

class Recovery : public ::testing::TestWithParam<RecoveryCase> {};

TEST_P(Recovery, ResumesWithinMaxRejectedPlusOneWindowsAndContinuesTheMap) {
  const RecoveryCase param = GetParam();
  const int bad_begin = 3, bad_end = 3 + param.bad_windows;
  SyntheticScene scene;
  FaultyEngine engine(scene, param.fault, bad_begin, bad_end);
  PipelineConfig config = smallConfig();
  config.overlap_policy = param.policy;
  ASSERT_EQ(config.max_rejected_windows, 3);  // the default
  Pipeline pipeline(config, engine);
  const StreamRun run = runAll(pipeline, scene, 0, 110);

  // Outputs resume within max_rejected_windows + 1 windows after the stretch: the first good
  // window may still be rejected against anchors taken from a garbage window that a restart
  // accepted during the stretch (garbage depth), at most max_rejected_windows times, and then the
  // restart's window is accepted.
  int first_good = -1;
  for (const auto& r : run.results) {
    if (r.window_id >= bad_end && !r.rejected) {
      first_good = r.window_id;
      break;
    }
  }
  ASSERT_GE(first_good, bad_end) << "outputs never resumed";
  EXPECT_LE(first_good - bad_end, config.max_rejected_windows);
  for (const auto& r : run.results) {
    if (r.window_id > first_good) {
      EXPECT_FALSE(r.rejected) << r.window_id << ": " << r.reason;
    }
  }

  const PipelineStats stats = pipeline.stats();
  // The engine's failures are seen by the pipeline, so exactly one restart; garbage depth may be
  // accepted once as a restarted chain, whose anchors then cost a second restart.
  if (param.fault == Fault::kGarbageDepth && param.bad_windows > config.max_rejected_windows) {
    EXPECT_GE(stats.recoveries, 1u);
    EXPECT_LE(stats.recoveries, 2u);
  } else {
    EXPECT_EQ(stats.recoveries, 1u);
  }
  EXPECT_EQ(stats.segment, static_cast<int>(stats.recoveries));
  EXPECT_EQ(stats.consecutive_rejected, 0u);

  // Segment bookkeeping on the results: the first window starts segment 0, every restart's
  // first accepted window starts the next one, in the same global frame.
  std::vector<const WindowResult*> starts;
  int last_segment = 0;
  for (const auto& r : run.results) {
    EXPECT_GE(r.segment, last_segment);
    if (!r.rejected) last_segment = r.segment;
    if (!r.new_segment) continue;
    EXPECT_FALSE(r.rejected);
    starts.push_back(&r);
  }
  ASSERT_EQ(starts.size(), stats.recoveries + 1);
  EXPECT_EQ(starts[0]->segment_reason, "start");
  EXPECT_TRUE(starts[0]->first_in_chain);
  for (std::size_t i = 1; i < starts.size(); ++i) {
    EXPECT_EQ(starts[i]->segment, static_cast<int>(i));
    EXPECT_FALSE(starts[i]->first_in_chain);
    EXPECT_EQ(starts[i]->num_shared, 0);
    EXPECT_EQ(starts[i]->segment_reason.rfind("recovery after 3 rejected windows: ", 0), 0u)
        << starts[i]->segment_reason;
  }

  // Every frame is output at most once; all frames of the windows from first_good on are out.
  std::map<std::int64_t, const FrameOutput*> by_index;
  for (const auto& o : run.outputs) {
    EXPECT_TRUE(by_index.emplace(o.index, &o).second) << "frame " << o.index << " twice";
  }
  for (const auto& r : run.results) {
    if (r.window_id < first_good || r.rejected) continue;
    for (std::size_t i = 0; i < r.keyframe_ids.size(); ++i) {
      EXPECT_EQ(by_index.count(r.keyframe_ids[i]), 1u) << "frame " << r.keyframe_ids[i];
    }
  }

  // Continuity: each restarted segment's first camera sits exactly at the old chain's newest
  // camera (constant position), so the map does not jump at the seam; within the segment the
  // poses are exact up to one similarity, whose scale is the old chain's within the ratio of
  // two windows' mean depths (< 2 in this room).
  std::map<int, std::vector<const FrameOutput*>> by_segment;
  for (const auto& [index, o] : by_index)
    by_segment[run.segment_of_window.at(o->window_id)].push_back(o);
  std::map<int, double> scale_of_segment;  // metres per chain unit
  for (const auto& [segment, outs] : by_segment) {
    std::vector<Eigen::Vector3d> est, gt;
    for (const FrameOutput* o : outs) {
      est.push_back(o->T_W_C.translation());
      gt.push_back(scene.pose(static_cast<int>(o->index)).translation());
    }
    if (outs.size() < 3) continue;
    double s = 0.0;
    const double ate = testing::ateRmse(est, gt, true, &s);
    scale_of_segment[segment] = s;
    // Garbage depth never moves a pose in this engine, so every segment is exact.
    EXPECT_LT(ate, 1e-5) << "segment " << segment;
  }
  for (int segment = 1; segment <= stats.segment; ++segment) {
    ASSERT_TRUE(by_segment.count(segment - 1) && by_segment.count(segment));
    const FrameOutput* last_old = by_segment[segment - 1].back();
    const FrameOutput* first_new = by_segment[segment].front();
    EXPECT_LT((first_new->T_W_C.translation() - last_old->T_W_C.translation()).norm(), 1e-9)
        << "segment " << segment;
    EXPECT_LT(geometry::rotationDistance(first_new->T_W_C.linear(), last_old->T_W_C.linear()),
              1e-9);
    if (scale_of_segment.count(segment) && scale_of_segment.count(segment - 1)) {
      const double ratio = scale_of_segment[segment] / scale_of_segment[segment - 1];
      std::cout << faultName(param.fault) << ": segment " << segment << " scale ratio " << ratio
                << "\n";
      EXPECT_GT(ratio, 0.5);
      EXPECT_LT(ratio, 2.0);
    }
  }

  // The map frame is not re-anchored by a restart.
  MapAnchor anchor(MapAlignment::kCamera);
  std::optional<Eigen::Isometry3d> first_anchor;
  for (const auto& r : run.results) {
    anchor.observe(r);
    if (!anchor.anchored()) continue;
    if (!first_anchor) first_anchor = anchor.T_map_chain();
    EXPECT_TRUE(anchor.T_map_chain().isApprox(*first_anchor, 1e-12));
  }
}

std::string recoveryCaseName(const ::testing::TestParamInfo<RecoveryCase>& info) {
  return faultName(info.param.fault) + "_" + std::to_string(info.param.bad_windows) + "_" +
         overlapPolicyName(info.param.policy);
}

INSTANTIATE_TEST_SUITE_P(
    Faults, Recovery,
    ::testing::Values(RecoveryCase{Fault::kThrow, 2, OverlapPolicy::kFirst},
                      RecoveryCase{Fault::kThrow, 3, OverlapPolicy::kFirst},
                      RecoveryCase{Fault::kThrow, 8, OverlapPolicy::kFirst},
                      RecoveryCase{Fault::kInvalidPose, 5, OverlapPolicy::kFirst},
                      RecoveryCase{Fault::kGarbageDepth, 3, OverlapPolicy::kFirst},
                      RecoveryCase{Fault::kGarbageDepth, 5, OverlapPolicy::kFirst},
                      RecoveryCase{Fault::kThrow, 5, OverlapPolicy::kLatest},
                      RecoveryCase{Fault::kGarbageDepth, 5, OverlapPolicy::kBestConfidence},
                      RecoveryCase{Fault::kThrow, 3, OverlapPolicy::kFuse}),
    recoveryCaseName);

TEST(PipelineRecovery, OneOrTwoRejectionsDoNotRestart) {
  SyntheticScene scene;
  for (int bad = 1; bad <= 2; ++bad) {
    // Without the span limit the old shared frames stay valid: the chain aligns again.
    FaultyEngine engine(scene, Fault::kThrow, 3, 3 + bad, 0);
    Pipeline pipeline(smallConfig(), engine);
    const StreamRun run = runAll(pipeline, scene, 0, 60);
    int rejected = 0;
    for (const auto& r : run.results) {
      rejected += r.rejected;
      EXPECT_EQ(r.segment, 0);
      EXPECT_EQ(r.new_segment, r.window_id == 0);
    }
    EXPECT_EQ(rejected, bad);
    const PipelineStats stats = pipeline.stats();
    EXPECT_EQ(stats.recoveries, 0u);
    EXPECT_EQ(stats.segment, 0);
    EXPECT_EQ(stats.consecutive_rejected, 0u);
    // The window after the stretch shares the frames the first rejected one shared.
    const WindowResult& after = run.results[3 + bad];
    EXPECT_FALSE(after.rejected) << after.reason;
    EXPECT_EQ(after.num_shared, 3);
    EXPECT_EQ(after.keyframe_ids.front(), run.results[3].keyframe_ids.front());
  }
}

TEST(PipelineRecovery, ZeroNeverRestarts) {
  SyntheticScene scene;
  FaultyEngine engine(scene, Fault::kThrow, 3, 6);
  PipelineConfig config = smallConfig();
  config.max_rejected_windows = 0;
  Pipeline pipeline(config, engine);
  const StreamRun run = runAll(pipeline, scene, 0, 80);
  // Stuck on the stale shared frames: every later window is rejected and the map stops.
  for (const auto& r : run.results) {
    EXPECT_EQ(r.segment, 0);
    if (r.window_id >= 3) {
      EXPECT_TRUE(r.rejected) << r.window_id;
    }
  }
  const PipelineStats stats = pipeline.stats();
  EXPECT_EQ(stats.recoveries, 0u);
  EXPECT_EQ(stats.consecutive_rejected, stats.windows - 3);
  EXPECT_GT(stats.consecutive_rejected, 10u);
  // Negative is a config error naming the field.
  config.max_rejected_windows = -1;
  EXPECT_NE(config.validate().find("max_rejected_windows"), std::string::npos);
  EXPECT_THROW(Pipeline(config, engine), Error);
}

TEST(PipelineRecovery, ResetStartsANewSegment) {
  SyntheticScene scene;
  SyntheticEngine engine(scene, {}, 1);
  Pipeline pipeline(smallConfig(), engine);
  const StreamRun first = runAll(pipeline, scene, 0, 12);
  ASSERT_FALSE(first.results.empty());
  EXPECT_TRUE(first.results.front().new_segment);
  EXPECT_EQ(first.results.front().segment_reason, "start");
  for (std::size_t i = 1; i < first.results.size(); ++i) {
    EXPECT_FALSE(first.results[i].new_segment);
    EXPECT_TRUE(first.results[i].segment_reason.empty());
  }
  pipeline.reset();
  EXPECT_EQ(pipeline.stats().segment, 1);
  const StreamRun second = runAll(pipeline, scene, 20, 36);
  ASSERT_FALSE(second.results.empty());
  const WindowResult& r = second.results.front();
  EXPECT_TRUE(r.new_segment);
  EXPECT_TRUE(r.first_in_chain);  // a reset re-defines the global frame
  EXPECT_EQ(r.segment, 1);
  EXPECT_EQ(r.segment_reason, "reset");
  for (std::size_t i = 1; i < second.results.size(); ++i) {
    EXPECT_FALSE(second.results[i].new_segment);
    EXPECT_EQ(second.results[i].segment, 1);
  }
  EXPECT_EQ(pipeline.stats().recoveries, 0u);
}

TEST(PipelineRecovery, RejectionsBeforeTheFirstAcceptedWindowNeedNoRestart) {
  SyntheticScene scene;
  FaultyEngine engine(scene, Fault::kThrow, 0, 4);
  Pipeline pipeline(smallConfig(), engine);
  const StreamRun run = runAll(pipeline, scene, 0, 60);
  ASSERT_GE(run.results.size(), 5u);
  for (int i = 0; i < 4; ++i) EXPECT_TRUE(run.results[i].rejected);
  const WindowResult& first = run.results[4];
  EXPECT_FALSE(first.rejected);
  EXPECT_TRUE(first.first_in_chain);
  EXPECT_TRUE(first.new_segment);
  EXPECT_EQ(first.segment_reason, "start");
  EXPECT_EQ(first.segment, 0);
  EXPECT_EQ(pipeline.stats().recoveries, 0u);
}

TEST(PipelineTrajectory, KeepsTheNewestEntriesWhenBounded) {
  SyntheticScene scene;
  SyntheticEngine engine_a(scene, {}, 1), engine_b(scene, {}, 1);
  PipelineConfig config = smallConfig();
  Pipeline unbounded(config, engine_a);
  config.max_trajectory_length = 10;
  Pipeline bounded(config, engine_b);
  runAll(unbounded, scene, 0, 40);
  runAll(bounded, scene, 0, 40);
  EXPECT_EQ(unbounded.trajectory().size(), 40u);
  ASSERT_EQ(bounded.trajectory().size(), 10u);
  EXPECT_EQ(bounded.trajectory().maxLength(), 10u);
  EXPECT_EQ(bounded.trajectory().numDropped(), 30u);
  const auto entries = bounded.trajectory().entries();
  for (std::size_t i = 0; i < entries.size(); ++i) {
    EXPECT_EQ(entries[i].keyframe_id, static_cast<std::int64_t>(30 + i));
    const auto same = unbounded.trajectory().find(entries[i].keyframe_id);
    ASSERT_TRUE(same.has_value());
    EXPECT_TRUE(same->T_W_C.isApprox(entries[i].T_W_C, 1e-12));
  }
  EXPECT_FALSE(bounded.trajectory().find(29).has_value());
}

}  // namespace
}  // namespace carve::stream
