#include "carve_ros/core/stream/window_aligner.h"

#include <random>
#include <tuple>

#include <gtest/gtest.h>

#include "carve_ros/core/common/error.h"
#include "synthetic_scene.h"

namespace carve::stream {
namespace {

using testing::Corruption;
using testing::SyntheticScene;

std::vector<AnchorFrame> exactAnchors(const SyntheticScene& scene, const std::vector<int>& ks) {
  std::vector<AnchorFrame> anchors;
  for (int k : ks) {
    AnchorFrame a;
    a.keyframe_id = k;
    a.T_W_C = scene.pose(k);
    a.depth = scene.depth(k);
    a.confidence = cv::Mat(a.depth.size(), CV_32FC1, cv::Scalar(5.0f));
    a.camera = scene.camera();
    anchors.push_back(a);
  }
  return anchors;
}

struct Errors {
  double log_scale, rot_deg, trans;  // trans: worst camera-centre error (m) over the path
};

// S_W_L estimates vs truth; the translation is judged where it matters, on camera centres.
Errors compare(const geometry::Sim3& est, const geometry::Sim3& truth,
               const SyntheticScene& scene) {
  double worst = 0.0;
  const geometry::Sim3 S_L_W = truth.inverse();
  for (int k = 0; k < 60; k += 5) {
    const Eigen::Vector3d p = scene.pose(k).translation();
    worst = std::max(worst, (est.apply(S_L_W.apply(p)) - p).norm());
  }
  return {std::abs(std::log(est.scale / truth.scale)),
          geometry::rotationDistance(est.R, truth.R) * 180.0 / M_PI, worst};
}

class AlignerMethods : public ::testing::TestWithParam<AlignMethod> {};

TEST_P(AlignerMethods, RecoversRandomSim3ExactData) {
  SyntheticScene scene;
  std::mt19937 rng(3);
  WindowAlignerConfig config;
  config.method = GetParam();
  const WindowAligner aligner(config);
  const std::vector<int> shared = {10, 11, 12, 13};
  for (int trial = 0; trial < 5; ++trial) {
    geometry::Sim3 S_L_W;
    const auto pred = scene.window({10, 11, 12, 13, 14, 15}, Corruption{}, rng, &S_L_W);
    const std::vector<engine::FramePrediction> frames(pred.frames.begin(), pred.frames.begin() + 4);
    const AlignmentReport r = aligner.align(exactAnchors(scene, shared), frames);
    ASSERT_TRUE(r.ok) << r.reason;
    const Errors e = compare(r.S_W_L, S_L_W.inverse(), scene);
    EXPECT_LT(e.log_scale, 1e-5);
    EXPECT_LT(e.rot_deg, 1e-3);
    EXPECT_LT(e.trans, 1e-4);
    EXPECT_LT(r.relative_residual, 1e-5);
    EXPECT_EQ(r.shared_frames, 4);
    EXPECT_GT(r.inliers, 0.9 * r.correspondences);
  }
}

// 30% gross outliers with confidence as good as the inliers', 2% depth noise, 3% FoV error.
TEST_P(AlignerMethods, SurvivesThirtyPercentOutliersNoiseAndFovError) {
  SyntheticScene scene;
  std::mt19937 rng(5);
  WindowAlignerConfig config;
  config.method = GetParam();
  const WindowAligner aligner(config);
  Corruption c;
  c.depth_noise = 0.02;
  c.outlier_fraction = 0.3;
  c.fov_error = 0.03;
  for (int trial = 0; trial < 5; ++trial) {
    geometry::Sim3 S_L_W;
    const auto pred = scene.window({20, 21, 22, 23, 24}, c, rng, &S_L_W);
    const std::vector<engine::FramePrediction> frames(pred.frames.begin(), pred.frames.begin() + 4);
    const AlignmentReport r = aligner.align(exactAnchors(scene, {20, 21, 22, 23}), frames);
    ASSERT_TRUE(r.ok) << r.reason;
    const Errors e = compare(r.S_W_L, S_L_W.inverse(), scene);
    EXPECT_LT(e.log_scale, 5e-3) << alignMethodName(GetParam());
    EXPECT_LT(e.rot_deg, 0.2);
    EXPECT_LT(e.trans, 0.02);
    EXPECT_GT(r.inlier_fraction, 0.6);
    EXPECT_LT(r.inlier_fraction, 0.8);
  }
}

INSTANTIATE_TEST_SUITE_P(All, AlignerMethods,
                         ::testing::Values(AlignMethod::kMedianScalePoints,
                                           AlignMethod::kMedianScalePoses,
                                           AlignMethod::kSim3UmeyamaIrls),
                         [](const auto& info) { return alignMethodName(info.param); });

TEST(WindowAligner, PoseNoiseAveragesOverSharedFrames) {
  SyntheticScene scene;
  std::mt19937 rng(9);
  const WindowAligner aligner(WindowAlignerConfig{});
  Corruption c;
  c.trans_noise = 0.01;
  c.rot_noise_deg = 0.5;
  c.depth_noise = 0.02;
  for (int trial = 0; trial < 5; ++trial) {
    geometry::Sim3 S_L_W;
    const auto pred = scene.window({30, 31, 32, 33}, c, rng, &S_L_W);
    const AlignmentReport r = aligner.align(exactAnchors(scene, {30, 31, 32, 33}), pred.frames);
    ASSERT_TRUE(r.ok) << r.reason;
    const Errors e = compare(r.S_W_L, S_L_W.inverse(), scene);
    EXPECT_LT(e.rot_deg, 0.5);
    EXPECT_LT(e.trans, 0.03);
  }
}

TEST(WindowAligner, RejectsImplausibleWindowsWithAReason) {
  SyntheticScene scene;
  std::mt19937 rng(4);
  const WindowAligner aligner(WindowAlignerConfig{});
  const auto anchors = exactAnchors(scene, {5, 6});
  // Shared frames that are not the same frames: the poses disagree and residuals are large.
  const auto wrong = scene.window({40, 60}, Corruption{}, rng);
  AlignmentReport r = aligner.align(anchors, wrong.frames);
  EXPECT_FALSE(r.ok);
  EXPECT_FALSE(r.reason.empty());
  // A scale jump against the previous window.
  const auto right = scene.window({5, 6}, Corruption{}, rng);
  r = aligner.align(anchors, right.frames, 1e-3);
  EXPECT_FALSE(r.ok);
  EXPECT_NE(r.reason.find("scale jump"), std::string::npos) << r.reason;
  // Nothing confident enough to align.
  auto empty = right.frames;
  for (auto& f : empty) f.depth.setTo(std::numeric_limits<float>::quiet_NaN());
  r = aligner.align(anchors, empty);
  EXPECT_FALSE(r.ok);
  EXPECT_NE(r.reason.find("too few correspondences"), std::string::npos) << r.reason;
  EXPECT_THROW(aligner.align(anchors, {right.frames[0]}), Error);
}

TEST(WindowAligner, ConfigValidationAndNames) {
  WindowAlignerConfig config;
  EXPECT_TRUE(config.validate().empty());
  config.pixel_stride = 0;
  EXPECT_FALSE(config.validate().empty());
  EXPECT_THROW(WindowAligner{config}, Error);
  EXPECT_EQ(alignMethodFromName("sim3_umeyama_irls"), AlignMethod::kSim3UmeyamaIrls);
  EXPECT_THROW(alignMethodFromName("icp"), Error);
}

}  // namespace
}  // namespace carve::stream
