#include "carve_ros/core/stream/pipeline.h"

#include <cstring>
#include <functional>
#include <iostream>
#include <map>
#include <random>

#include <gtest/gtest.h>

#include "ate.h"
#include "carve_ros/core/common/error.h"
#include "carve_ros/core/eval/video_depth_metrics.h"
#include "carve_ros/core/geometry/umeyama.h"
#include "carve_ros/core/geometry/unprojection.h"
#include "synthetic_scene.h"

namespace carve::stream {
namespace {

using testing::Corruption;
using testing::SyntheticEngine;
using testing::SyntheticScene;

PipelineConfig smallConfig() {
  PipelineConfig config;
  config.keyframes.min_disparity_px = 0.0;  // every frame is a keyframe
  config.windows = {8, 3};
  config.output.confidence_threshold = 0.0;
  config.alignment.pixel_stride = 2;  // 128x96 test images: keep ~3k pairs per frame
  return config;
}

struct StreamRun {
  std::vector<WindowResult> results;
  std::vector<FrameOutput> outputs;
};

StreamRun runAll(Pipeline& pipeline, const SyntheticScene& scene, int frames,
                 const std::function<void(Frame&)>& decorate = {}) {
  StreamRun run;
  const auto take = [&run](std::vector<WindowResult> rs) {
    for (auto& r : rs) {
      for (auto& f : r.frames) run.outputs.push_back(f);
      run.results.push_back(std::move(r));
    }
  };
  for (int k = 0; k < frames; ++k) {
    Frame f = scene.frame(k);
    if (decorate) decorate(f);
    take(pipeline.push(std::move(f)));
  }
  take(pipeline.flush());
  return run;
}

double ateOf(const std::vector<FrameOutput>& outputs, const SyntheticScene& scene, bool with_scale,
             double* scale = nullptr) {
  std::vector<Eigen::Vector3d> est, gt;
  for (const auto& o : outputs) {
    est.push_back(o.T_W_C.translation());
    gt.push_back(scene.pose(static_cast<int>(o.index)).translation());
  }
  return testing::ateRmse(est, gt, with_scale, scale);
}

// Per-pixel depth noise and per-frame pose noise, as the ground-truth engine's streaming
// corruption.
Corruption noisyPredictions() {
  Corruption c;
  c.depth_noise = 0.02;
  c.trans_noise = 0.01;
  c.rot_noise_deg = 0.5;
  return c;
}

class Policies : public ::testing::TestWithParam<OverlapPolicy> {};

TEST_P(Policies, ChainingExactWindowsRecoversThePoses) {
  SyntheticScene scene;
  SyntheticEngine engine(scene, Corruption{}, 1);
  PipelineConfig config = smallConfig();
  config.overlap_policy = GetParam();
  Pipeline pipeline(config, engine);
  const int frames = 40;  // windows [0,8) [5,13) ... and a flushed tail
  const StreamRun run = runAll(pipeline, scene, frames);
  // Every frame exactly once, in order.
  ASSERT_EQ(static_cast<int>(run.outputs.size()), frames);
  std::vector<std::int64_t> seen;
  for (const auto& o : run.outputs) seen.push_back(o.index);
  std::sort(seen.begin(), seen.end());
  for (int k = 0; k < frames; ++k) EXPECT_EQ(seen[k], k);
  for (const auto& r : run.results) EXPECT_FALSE(r.rejected) << r.reason;
  EXPECT_LT(ateOf(run.outputs, scene, true), 1e-5);
  // Relative rotations too (the global frame is window 0's arbitrary frame).
  const Eigen::Matrix3d R0 = run.outputs.front().T_W_C.linear();
  const Eigen::Matrix3d G0 = scene.pose(0).linear();
  for (const auto& o : run.outputs) {
    const Eigen::Matrix3d rel_est = R0.transpose() * o.T_W_C.linear();
    const Eigen::Matrix3d rel_gt = G0.transpose() * scene.pose(static_cast<int>(o.index)).linear();
    EXPECT_LT(geometry::rotationDistance(rel_est, rel_gt), 1e-5);
  }
  const PipelineStats stats = pipeline.stats();
  EXPECT_EQ(stats.frames_in, static_cast<std::uint64_t>(frames));
  EXPECT_EQ(stats.keyframes, static_cast<std::uint64_t>(frames));
  EXPECT_EQ(stats.windows, 8u);  // 1 + (40-8)/5 = 7 full windows + tail
  EXPECT_EQ(stats.windows_rejected, 0u);
  EXPECT_EQ(stats.frames_output, static_cast<std::uint64_t>(frames));
  EXPECT_EQ(pipeline.trajectory().size(), static_cast<std::size_t>(frames));
}

INSTANTIATE_TEST_SUITE_P(All, Policies,
                         ::testing::Values(OverlapPolicy::kFirst, OverlapPolicy::kLatest,
                                           OverlapPolicy::kBestConfidence, OverlapPolicy::kFuse),
                         [](const auto& info) { return overlapPolicyName(info.param); });

// The same noisy stream under kFirst, kLatest and kFuse: a frame two windows saw is published by
// kFuse at the mean of the two windows' poses (kFirst's and kLatest's) with the newer window's
// depth; every other frame is the same under all three.
TEST(Pipeline, FusePublishesTheMeanOfTheWindowsPosesOfASharedFrame) {
  SyntheticScene scene;
  const Corruption c = noisyPredictions();
  std::map<OverlapPolicy, std::map<std::int64_t, FrameOutput>> by_policy;
  for (OverlapPolicy policy :
       {OverlapPolicy::kFirst, OverlapPolicy::kLatest, OverlapPolicy::kFuse}) {
    SyntheticEngine engine(scene, c, 3);
    PipelineConfig config = smallConfig();
    config.overlap_policy = policy;
    Pipeline pipeline(config, engine);
    const StreamRun run = runAll(pipeline, scene, 40);
    ASSERT_EQ(run.outputs.size(), 40u);
    for (const FrameOutput& o : run.outputs) by_policy[policy][o.index] = o;
    // The trajectory keeps what was published.
    for (const KeyframePose& k : pipeline.trajectory().entries()) {
      EXPECT_TRUE(k.T_W_C.isApprox(by_policy[policy][k.index].T_W_C, 1e-12)) << k.index;
    }
  }
  int shared = 0;
  for (const auto& [index, fused] : by_policy[OverlapPolicy::kFuse]) {
    const FrameOutput& first = by_policy[OverlapPolicy::kFirst][index];
    const FrameOutput& latest = by_policy[OverlapPolicy::kLatest][index];
    ASSERT_EQ(fused.depth.size(), latest.depth.size());
    ASSERT_TRUE(fused.depth.isContinuous() && latest.depth.isContinuous());
    EXPECT_EQ(std::memcmp(fused.depth.data, latest.depth.data, fused.depth.total() * sizeof(float)),
              0)
        << index;  // bit for bit, NaNs included
    if (first.window_id == latest.window_id) {
      EXPECT_TRUE(fused.T_W_C.isApprox(first.T_W_C, 1e-12)) << index;
      continue;
    }
    ++shared;
    const Eigen::Vector3d mid = 0.5 * (first.T_W_C.translation() + latest.T_W_C.translation());
    EXPECT_LT((fused.T_W_C.translation() - mid).norm(), 1e-9) << index;
    const double apart = geometry::rotationDistance(first.T_W_C.linear(), latest.T_W_C.linear());
    EXPECT_GT(apart, 1e-4) << index;  // the noise makes the two windows disagree
    EXPECT_NEAR(geometry::rotationDistance(fused.T_W_C.linear(), first.T_W_C.linear()), apart / 2,
                1e-9);
    EXPECT_NEAR(geometry::rotationDistance(fused.T_W_C.linear(), latest.T_W_C.linear()), apart / 2,
                1e-9);
    EXPECT_EQ(fused.window_id, latest.window_id);
  }
  EXPECT_EQ(shared, 7 * 3);  // 8 windows of 8 sharing 3 frames each
}

class ChainMethods : public ::testing::TestWithParam<AlignMethod> {};

TEST_P(ChainMethods, NoisyWindowsWithOutliersChainWithSmallDrift) {
  SyntheticScene scene;
  Corruption c = noisyPredictions();
  c.outlier_fraction = 0.3;
  c.fov_error = 0.03;
  SyntheticEngine engine(scene, c, 7);
  PipelineConfig config = smallConfig();
  config.alignment.method = GetParam();
  Pipeline pipeline(config, engine);
  const StreamRun run = runAll(pipeline, scene, 60);
  for (const auto& r : run.results) EXPECT_FALSE(r.rejected) << r.reason;
  ASSERT_EQ(run.outputs.size(), 60u);
  // The path spans ~3.5 m; 0.5 deg / 1 cm per-frame noise over 11 links.
  const double ate = ateOf(run.outputs, scene, true);
  std::cout << alignMethodName(GetParam()) << " ATE " << ate << " m\n";
  // The classic Sim(3)-Umeyama recipe drifts more (its scale is biased by depth noise).
  EXPECT_LT(ate, GetParam() == AlignMethod::kSim3UmeyamaIrls ? 0.1 : 0.03);
  for (const auto& r : run.results) {
    if (r.first_in_chain) continue;
    EXPECT_GT(r.alignment.inliers, 0);
    EXPECT_GT(r.alignment.residual, 0.0);
  }
}

INSTANTIATE_TEST_SUITE_P(All, ChainMethods,
                         ::testing::Values(AlignMethod::kMedianScalePoints,
                                           AlignMethod::kMedianScalePoses,
                                           AlignMethod::kSim3UmeyamaIrls),
                         [](const auto& info) { return alignMethodName(info.param); });

// An engine that returns garbage for one window: that window is rejected and the chain goes
// on from the frames it shared.
class FlakyEngine : public WindowEngine {
 public:
  FlakyEngine(const SyntheticScene& scene, int bad_call) : inner_(scene, {}, 3), bad_(bad_call) {}
  engine::WindowPrediction predict(const std::vector<Frame>& frames) override {
    auto pred = inner_.predict(frames);
    if (call_++ == bad_) {
      for (auto& f : pred.frames) {
        cv::randu(f.depth, cv::Scalar(0.1), cv::Scalar(10.0));
      }
    }
    return pred;
  }
  std::string name() const override { return "flaky"; }

 private:
  SyntheticEngine inner_;
  int bad_;
  int call_ = 0;
};

TEST(Pipeline, RejectsAnImplausibleWindowAndKeepsTheChain) {
  SyntheticScene scene;
  FlakyEngine engine(scene, 2);
  Pipeline pipeline(smallConfig(), engine);
  const StreamRun run = runAll(pipeline, scene, 40);
  int rejected = 0;
  for (const auto& r : run.results) {
    if (!r.rejected) continue;
    ++rejected;
    EXPECT_EQ(r.window_id, 2);
    EXPECT_NE(r.reason.find("alignment"), std::string::npos) << r.reason;
    EXPECT_TRUE(r.frames.empty());
  }
  EXPECT_EQ(rejected, 1);
  EXPECT_EQ(pipeline.stats().windows_rejected, 1u);
  // The rejected window's 5 new frames are missing; the rest is exact.
  EXPECT_EQ(run.outputs.size(), 35u);
  EXPECT_LT(ateOf(run.outputs, scene, true), 1e-5);
}

TEST(Pipeline, ScaleModes) {
  SyntheticScene scene;
  // None: window-normalised and flagged.
  {
    SyntheticEngine engine(scene, {}, 2);
    Pipeline pipeline(smallConfig(), engine);
    const StreamRun run = runAll(pipeline, scene, 20);
    for (const auto& o : run.outputs) {
      EXPECT_EQ(o.scale.mode, ScaleMode::kNone);
      EXPECT_FALSE(o.scale.metric);
    }
    double s = 0.0;
    ateOf(run.outputs, scene, true, &s);
    EXPECT_GT(std::abs(std::log(s)), 0.01);  // not metric
  }
  // Fixed: outputs are the chain times the factor.
  {
    SyntheticEngine engine_a(scene, {}, 2), engine_b(scene, {}, 2);
    PipelineConfig config = smallConfig();
    Pipeline plain(config, engine_a);
    config.scale.mode = ScaleMode::kFixed;
    config.scale.fixed_scale = 3.0;
    Pipeline fixed(config, engine_b);
    const StreamRun a = runAll(plain, scene, 20), b = runAll(fixed, scene, 20);
    ASSERT_EQ(a.outputs.size(), b.outputs.size());
    for (std::size_t i = 0; i < a.outputs.size(); ++i) {
      EXPECT_LT((3.0 * a.outputs[i].T_W_C.translation() - b.outputs[i].T_W_C.translation()).norm(),
                1e-9);
      EXPECT_TRUE(b.outputs[i].scale.metric);
    }
  }
  // Metric depth and external trajectory: metric after SE(3) alignment alone.
  for (const ScaleMode mode : {ScaleMode::kMetricDepth, ScaleMode::kExternalTrajectory}) {
    Corruption c;
    c.depth_noise = 0.02;
    SyntheticEngine engine(scene, c, 4);
    PipelineConfig config = smallConfig();
    config.scale.mode = mode;
    Pipeline pipeline(config, engine);
    const StreamRun run = runAll(pipeline, scene, 30, [&](Frame& f) {
      if (mode == ScaleMode::kMetricDepth) {
        f.ground_truth.depth_m = scene.depth(static_cast<int>(f.index));
        f.ground_truth.T_W_C.reset();
      }
    });
    const ScaleEstimate final_scale = pipeline.scale();
    EXPECT_TRUE(final_scale.metric) << scaleModeName(mode);
    EXPECT_EQ(final_scale.mode, mode);
    std::vector<Eigen::Vector3d> est, gt;
    for (const auto& e : pipeline.trajectory().entries()) {
      est.push_back(e.T_W_C.translation() * final_scale.scale);
      gt.push_back(scene.pose(static_cast<int>(e.index)).translation());
    }
    double s = 0.0;
    std::cout << scaleModeName(mode) << " scale " << final_scale.scale << " SE3 ATE "
              << testing::ateRmse(est, gt, false) << "\n";
    EXPECT_LT(testing::ateRmse(est, gt, false), 0.01) << scaleModeName(mode);
    testing::ateRmse(est, gt, true, &s);
    EXPECT_NEAR(s, 1.0, 0.01) << scaleModeName(mode);
    // Output depth is metric too.
    const FrameOutput& o = run.outputs.back();
    const cv::Mat truth = scene.depth(static_cast<int>(o.index));
    EXPECT_NEAR(o.depth.at<float>(40, 60) / truth.at<float>(40, 60), 1.0, 0.08);
  }
}

TEST(Pipeline, ConfigValidationNamesTheField) {
  PipelineConfig config;
  EXPECT_TRUE(config.validate().empty());
  config.windows.overlap = 0;
  EXPECT_NE(config.validate().find("windows:"), std::string::npos);
  SyntheticScene scene;
  SyntheticEngine engine(scene, {}, 1);
  EXPECT_THROW(Pipeline(config, engine), Error);
  EXPECT_EQ(overlapPolicyFromName("best_confidence"), OverlapPolicy::kBestConfidence);
  EXPECT_EQ(overlapPolicyFromName("fuse"), OverlapPolicy::kFuse);
  EXPECT_THROW(scaleModeFromName("gps"), Error);
}

TEST(Pipeline, ResetStartsANewChain) {
  SyntheticScene scene;
  SyntheticEngine engine(scene, {}, 1);
  Pipeline pipeline(smallConfig(), engine);
  runAll(pipeline, scene, 12);
  pipeline.reset();
  EXPECT_EQ(pipeline.trajectory().size(), 0u);
  std::vector<WindowResult> results;
  for (int k = 0; k < 8; ++k) {
    for (auto& r : pipeline.push(scene.frame(k))) results.push_back(std::move(r));
  }
  ASSERT_EQ(results.size(), 1u);
  EXPECT_TRUE(results[0].first_in_chain);
  EXPECT_EQ(results[0].frames.size(), 8u);
}

}  // namespace
}  // namespace carve::stream

namespace carve::stream {
namespace {

// The nodelet's producer enqueues while the worker processes: process(1) must hand back each
// window as it is done instead of draining a buffer that a live stream keeps filling.
TEST(Pipeline, ProcessReturnsAtMostTheWindowsAskedFor) {
  testing::SyntheticScene scene;
  testing::SyntheticEngine engine(scene, testing::Corruption{}, 1);
  PipelineConfig config;
  config.keyframes.min_disparity_px = 0.0;
  config.windows = {4, 1};
  config.buffer.capacity = 64;
  config.output.confidence_threshold = 0.0;
  config.alignment.pixel_stride = 2;
  Pipeline pipeline(config, engine);
  for (int k = 0; k < 10; ++k) ASSERT_TRUE(pipeline.enqueue(scene.frame(k)));  // 3 windows
  const auto first = pipeline.process(1);
  ASSERT_EQ(first.size(), 1u);
  EXPECT_EQ(first[0].window_id, 0);
  const auto second = pipeline.process(1);
  ASSERT_EQ(second.size(), 1u);
  EXPECT_EQ(second[0].window_id, 1);
  const auto rest = pipeline.process();
  ASSERT_EQ(rest.size(), 1u);
  EXPECT_EQ(rest[0].window_id, 2);
  EXPECT_TRUE(pipeline.process(1).empty());
}

}  // namespace
}  // namespace carve::stream

namespace carve::stream {
namespace {

// Video-depth abs-rel (one median scale for the run) of the outputs against the scene.
double depthAbsRel(const std::vector<FrameOutput>& outputs, const testing::SyntheticScene& scene) {
  std::vector<cv::Mat> gt, pred;
  for (const auto& o : outputs) {
    gt.push_back(scene.depth(static_cast<int>(o.index)));
    pred.push_back(o.depth);
  }
  return eval::evaluateDepth(gt, pred, eval::DepthAlignment::kSequence).abs_rel;
}

StreamRun runIntrinsics(const testing::SyntheticScene& scene, IntrinsicsMode mode,
                        CalibratedDepth depth, bool with_calibration) {
  testing::Corruption corruption;
  corruption.fov_error = 0.2;  // uniform in +-20 % per window
  corruption.depth_noise = 0.01;
  testing::SyntheticEngine engine(scene, corruption, 7);
  PipelineConfig config = smallConfig();
  config.intrinsics.mode = mode;
  config.intrinsics.depth = depth;
  Pipeline pipeline(config, engine);
  return runAll(pipeline, scene, 40, [&](Frame& f) {
    if (with_calibration) f.calibration = scene.camera();
  });
}

// RMS 3D error of the outputs' points (depth unprojected with the output camera and pose)
// against the scene's, after one Sim(3) fit over all pairs, relative to the mean distance:
// the cloud's error, which a wrong camera makes worse even where the depth is right.
double pointError(const std::vector<FrameOutput>& outputs, const testing::SyntheticScene& scene) {
  std::vector<Eigen::Vector3d> est, gt;
  for (const auto& o : outputs) {
    const int k = static_cast<int>(o.index);
    const cv::Mat truth = scene.depth(k);
    for (int v = 0; v < o.depth.rows; v += 6) {
      for (int u = 0; u < o.depth.cols; u += 6) {
        const float d = o.depth.at<float>(v, u);
        if (!geometry::validDepth(d)) continue;
        est.push_back(o.T_W_C * (o.camera.ray(u, v) * d));
        gt.push_back(scene.pose(k) * (scene.camera().ray(u, v) * truth.at<float>(v, u)));
      }
    }
  }
  Eigen::Matrix3Xd a(3, est.size()), b(3, gt.size());
  for (std::size_t i = 0; i < est.size(); ++i) {
    a.col(i) = est[i];
    b.col(i) = gt[i];
  }
  const auto S = geometry::umeyama(a, b, geometry::UmeyamaMode::kSim3);
  if (!S) return std::nan("");
  double sum = 0.0, dist = 0.0;
  for (Eigen::Index i = 0; i < a.cols(); ++i) {
    sum += (b.col(i) - S->apply(a.col(i))).squaredNorm();
    dist += (b.col(i) - scene.pose(0).translation()).norm();
  }
  return std::sqrt(sum / a.cols()) / (dist / a.cols());
}

TEST(PipelineIntrinsics, CalibrationFixesAWrongNetworkFov) {
  testing::SyntheticScene scene;
  const StreamRun estimated =
      runIntrinsics(scene, IntrinsicsMode::kEstimated, CalibratedDepth::kKeepDepth, true);
  const StreamRun calibrated =
      runIntrinsics(scene, IntrinsicsMode::kCalibrated, CalibratedDepth::kKeepDepth, true);
  const StreamRun ratio =
      runIntrinsics(scene, IntrinsicsMode::kCalibrated, CalibratedDepth::kFocalRatio, true);
  ASSERT_EQ(estimated.outputs.size(), 40u);
  ASSERT_EQ(calibrated.outputs.size(), 40u);
  ASSERT_EQ(ratio.outputs.size(), 40u);
  for (const auto& r : calibrated.results) EXPECT_FALSE(r.rejected) << r.reason;
  double max_error = 0.0;
  for (const auto& o : calibrated.outputs) {
    EXPECT_TRUE(o.calibrated);
    // The published camera is the calibration (the scene's preprocessing is the identity).
    EXPECT_NEAR(o.camera.fx, scene.camera().fx, 1e-9);
    EXPECT_NEAR(o.camera.cy, scene.camera().cy, 1e-9);
    EXPECT_NEAR(o.camera_original.fy, scene.camera().fy, 1e-9);
    EXPECT_NEAR(o.focal_error, o.camera_estimated.fx / scene.camera().fx - 1.0, 1e-12);
    max_error = std::max(max_error, std::abs(o.focal_error));
  }
  EXPECT_GT(max_error, 0.02);  // the engine's estimate is reported, not the calibration
  EXPECT_LE(max_error, 0.2 + 1e-9);
  for (const auto& o : estimated.outputs) {
    EXPECT_FALSE(o.calibrated);
    EXPECT_EQ(o.focal_error, 0.0);
  }
  const double abs_rel_estimated = depthAbsRel(estimated.outputs, scene);
  const double abs_rel_calibrated = depthAbsRel(calibrated.outputs, scene);
  const double abs_rel_ratio = depthAbsRel(ratio.outputs, scene);
  const double points_estimated = pointError(estimated.outputs, scene);
  const double points_calibrated = pointError(calibrated.outputs, scene);
  const double points_ratio = pointError(ratio.outputs, scene);
  const double ate_estimated = ateOf(estimated.outputs, scene, true);
  const double ate_calibrated = ateOf(calibrated.outputs, scene, true);
  const double ate_ratio = ateOf(ratio.outputs, scene, true);
  std::cout << "[ intrinsics ] estimated / keep_depth / focal_ratio: abs-rel " << abs_rel_estimated
            << " / " << abs_rel_calibrated << " / " << abs_rel_ratio << "; point error "
            << points_estimated << " / " << points_calibrated << " / " << points_ratio << "; ATE "
            << ate_estimated << " / " << ate_calibrated << " / " << ate_ratio << "\n";
  // This engine's depth is right and only its camera is wrong: keep_depth keeps the depth
  // (no worse than the 1 % noise) and fixes the geometry; focal_ratio moves the depth off.
  EXPECT_LT(abs_rel_calibrated, 1.02 * abs_rel_estimated);
  EXPECT_LT(points_calibrated, 0.5 * points_estimated);
  EXPECT_LT(ate_calibrated, 2.0 * ate_estimated + 1e-3);
  EXPECT_GT(points_ratio, points_calibrated);
  EXPECT_GT(ate_ratio, ate_calibrated);
}

TEST(PipelineIntrinsics, CalibratedWithoutCalibrationRejectsNamingTheFrame) {
  testing::SyntheticScene scene;
  testing::SyntheticEngine engine(scene, {}, 1);
  PipelineConfig config = smallConfig();
  config.intrinsics.mode = IntrinsicsMode::kCalibrated;
  Pipeline pipeline(config, engine);
  const StreamRun run = runAll(pipeline, scene, 8);
  ASSERT_FALSE(run.results.empty());
  EXPECT_TRUE(run.results[0].rejected);
  EXPECT_EQ(run.results[0].reason,
            "intrinsics: calibrated but frame synthetic/0 has no calibration (no valid "
            "CameraInfo)");
  EXPECT_TRUE(run.outputs.empty());
  EXPECT_EQ(engine.calls(), 0);  // rejected before the engine ran
}

TEST(PipelineIntrinsics, AutoWithoutCalibrationIsEstimated) {
  testing::SyntheticScene scene;
  const StreamRun estimated =
      runIntrinsics(scene, IntrinsicsMode::kEstimated, CalibratedDepth::kKeepDepth, false);
  const StreamRun automatic =
      runIntrinsics(scene, IntrinsicsMode::kAuto, CalibratedDepth::kKeepDepth, false);
  ASSERT_EQ(automatic.outputs.size(), estimated.outputs.size());
  ASSERT_FALSE(automatic.outputs.empty());
  for (std::size_t i = 0; i < automatic.outputs.size(); ++i) {
    const FrameOutput& a = automatic.outputs[i];
    const FrameOutput& e = estimated.outputs[i];
    EXPECT_FALSE(a.calibrated);
    EXPECT_EQ(a.focal_error, 0.0);
    EXPECT_EQ(a.camera.fx, e.camera.fx);
    EXPECT_EQ(a.camera_estimated.fx, a.camera.fx);
    EXPECT_TRUE(a.T_W_C.isApprox(e.T_W_C, 1e-12));
    EXPECT_EQ(cv::norm(a.depth, e.depth, cv::NORM_INF), 0.0);
  }
  // With a calibration, auto uses it.
  const StreamRun calibrated =
      runIntrinsics(scene, IntrinsicsMode::kAuto, CalibratedDepth::kKeepDepth, true);
  ASSERT_FALSE(calibrated.outputs.empty());
  EXPECT_TRUE(calibrated.outputs.front().calibrated);
}

}  // namespace
}  // namespace carve::stream
