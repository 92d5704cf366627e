#include "carve_ros/core/stream/window_aligner.h"

#include <cmath>
#include <limits>
#include <random>
#include <tuple>

#include <gtest/gtest.h>

#include "carve_ros/core/common/error.h"
#include "carve_ros/core/geometry/rotation.h"
#include "carve_ros/core/geometry/unprojection.h"
#include "carve_ros/core/geometry/weighted_median.h"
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

// At the network's size (~50k correspondences) the IRLS iterations run on a subsample, the
// last ones on all: as accurate as all in every iteration, under outliers, noise and FoV error.
TEST_P(AlignerMethods, SubsampledIrlsAtNetworkSizeMatchesTheFullFit) {
  SyntheticScene scene(518, 392);
  std::mt19937 rng(6);
  WindowAlignerConfig sampled_config;
  sampled_config.method = GetParam();
  WindowAlignerConfig full_config = sampled_config;
  full_config.irls_sample = 0;
  const WindowAligner sampled(sampled_config);
  const WindowAligner full(full_config);
  Corruption c;
  c.depth_noise = 0.02;
  c.outlier_fraction = 0.3;
  c.fov_error = 0.03;
  for (int trial = 0; trial < 2; ++trial) {
    geometry::Sim3 S_L_W;
    const auto pred = scene.window({20, 21, 22, 23}, c, rng, &S_L_W);
    const auto anchors = exactAnchors(scene, {20, 21, 22, 23});
    const AlignmentReport a = sampled.align(anchors, pred.frames);
    const AlignmentReport b = full.align(anchors, pred.frames);
    ASSERT_TRUE(a.ok) << a.reason;
    ASSERT_TRUE(b.ok) << b.reason;
    EXPECT_GT(a.correspondences, 4 * sampled_config.irls_sample);
    const Errors e = compare(a.S_W_L, S_L_W.inverse(), scene);
    EXPECT_LT(e.log_scale, 5e-3);
    EXPECT_LT(e.rot_deg, 0.2);
    EXPECT_LT(e.trans, 0.02);
    const Errors d = compare(a.S_W_L, b.S_W_L, scene);
    EXPECT_LT(d.log_scale, 1e-4);
    EXPECT_LT(d.rot_deg, 0.01);
    EXPECT_LT(d.trans, 1e-3);
    EXPECT_NEAR(a.inlier_fraction, b.inlier_fraction, 0.005);
  }
}

void expectSameReport(const AlignmentReport& a, const AlignmentReport& b) {
  EXPECT_EQ(a.ok, b.ok);
  EXPECT_EQ(a.reason, b.reason);
  EXPECT_EQ(a.correspondences, b.correspondences);
  EXPECT_EQ(a.inliers, b.inliers);
  EXPECT_EQ(a.S_W_L.scale, b.S_W_L.scale);
  EXPECT_EQ(a.S_W_L.R, b.S_W_L.R);
  EXPECT_EQ(a.S_W_L.t, b.S_W_L.t);
  EXPECT_EQ(a.residual, b.residual);
  EXPECT_EQ(a.pose_rotation_deg, b.pose_rotation_deg);
  EXPECT_EQ(a.pose_translation_rel, b.pose_translation_rel);
}

// The aligner reuses its buffers from window to window: windows of different sizes (more, then
// fewer, then more correspondences) through one aligner (and a copy of it) give exactly what
// fresh aligners give.
TEST_P(AlignerMethods, ReusedBuffersGiveTheFreshResult) {
  SyntheticScene scene;
  std::mt19937 rng(8);
  WindowAlignerConfig config;
  config.method = GetParam();
  Corruption c;
  c.depth_noise = 0.02;
  c.outlier_fraction = 0.2;
  struct Case {
    std::vector<AnchorFrame> anchors;
    std::vector<engine::FramePrediction> frames;
  };
  std::vector<Case> cases;
  for (const std::vector<int>& ks : std::vector<std::vector<int>>{
           {20, 21, 22, 23}, {30, 31}, {40, 41, 42, 43, 44}, {50, 51, 52}}) {
    cases.push_back({exactAnchors(scene, ks), scene.window(ks, c, rng).frames});
  }
  const WindowAligner reused(config);
  std::vector<AlignmentReport> fresh;
  for (const Case& k : cases) fresh.push_back(WindowAligner(config).align(k.anchors, k.frames));
  EXPECT_GT(fresh[0].correspondences, fresh[1].correspondences);
  EXPECT_GT(fresh[2].correspondences, fresh[0].correspondences);
  for (std::size_t i = 0; i < cases.size(); ++i) {
    SCOPED_TRACE(i);
    EXPECT_TRUE(fresh[i].ok) << fresh[i].reason;
    expectSameReport(reused.align(cases[i].anchors, cases[i].frames), fresh[i]);
  }
  const WindowAligner copy(reused);
  expectSameReport(copy.align(cases[1].anchors, cases[1].frames), fresh[1]);
  expectSameReport(reused.align(cases[0].anchors, cases[0].frames), fresh[0]);
}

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

// The scale of kMedianScalePoses is the weighted median of the depth ratios of the pixels both
// windows trust, as geometry::weightedMedian defines it. The aligner sorts ~50k ratios by radix
// and selects its medians by bucketing; quantised depths make ties in ratio (ordered by weight)
// common, and the result must still be that median exactly, over the same correspondences.
TEST(WindowAligner, ScaleIsExactlyTheWeightedMedianOfTheTrustedRatios) {
  const int w = 258, h = 194;
  const geometry::PinholeCamera camera{200.0, 200.0, 129.0, 97.0, w, h};
  std::mt19937 rng(17);
  std::uniform_int_distribution<int> level(4, 40);
  std::uniform_real_distribution<float> conf(1.0f, 10.0f);
  std::vector<AnchorFrame> anchors(3);
  std::vector<engine::FramePrediction> shared(3);
  for (int j = 0; j < 3; ++j) {
    AnchorFrame& a = anchors[j];
    engine::FramePrediction& p = shared[j];
    a.keyframe_id = j;
    a.camera = p.camera = camera;
    Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
    T.translation() = Eigen::Vector3d(0.1 * j, 0.0, 0.0);
    a.T_W_C = T;
    p.T_C_W = geometry::cameraFromWorldFromPose(T);
    a.depth = cv::Mat(h, w, CV_32FC1);
    p.depth = cv::Mat(h, w, CV_32FC1);
    a.confidence = cv::Mat(h, w, CV_32FC1);
    p.depth_conf = cv::Mat(h, w, CV_32FC1);
    for (int v = 0; v < h; ++v) {
      for (int u = 0; u < w; ++u) {
        p.depth.at<float>(v, u) = 0.25f * level(rng);
        a.depth.at<float>(v, u) = 0.5f * level(rng);           // ratios from a few hundred levels
        a.confidence.at<float>(v, u) = std::round(conf(rng));  // tied weights too
        p.depth_conf.at<float>(v, u) = conf(rng);
      }
    }
    a.depth.at<float>(5, 8) = std::numeric_limits<float>::quiet_NaN();
  }
  WindowAlignerConfig config;
  config.method = AlignMethod::kMedianScalePoses;
  const AlignmentReport report = WindowAligner(config).align(anchors, shared, 1.0);

  std::vector<double> ratios, weights;
  for (int j = 0; j < 3; ++j) {
    const AnchorFrame& a = anchors[j];
    const engine::FramePrediction& p = shared[j];
    std::vector<double> ca, cp;
    for (int v = 0; v < h; v += config.pixel_stride) {
      for (int u = 0; u < w; u += config.pixel_stride) {
        if (geometry::validDepth(a.depth.at<float>(v, u)))
          ca.push_back(a.confidence.at<float>(v, u));
        if (geometry::validDepth(p.depth.at<float>(v, u)))
          cp.push_back(p.depth_conf.at<float>(v, u));
      }
    }
    const double min_a = config.min_relative_confidence * geometry::median(ca);
    const double min_p = config.min_relative_confidence * geometry::median(cp);
    for (int v = 0; v < h; v += config.pixel_stride) {
      for (int u = 0; u < w; u += config.pixel_stride) {
        const float da = a.depth.at<float>(v, u), dp = p.depth.at<float>(v, u);
        const float fa = a.confidence.at<float>(v, u), fp = p.depth_conf.at<float>(v, u);
        if (!geometry::validDepth(da) || !geometry::validDepth(dp) || !(fa > min_a) ||
            !(fp > min_p))
          continue;
        ratios.push_back(static_cast<double>(da) / dp);
        weights.push_back(std::sqrt(static_cast<double>(fa) * fp));
      }
    }
  }
  EXPECT_EQ(report.correspondences, static_cast<int>(ratios.size()));
  EXPECT_EQ(report.S_W_L.scale, geometry::weightedMedian(ratios, weights));
}

TEST(WindowAligner, ConfigValidationAndNames) {
  WindowAlignerConfig config;
  EXPECT_TRUE(config.validate().empty());
  {
    WindowAlignerConfig bad;
    bad.irls_sample = -1;
    EXPECT_NE(bad.validate().find("irls_sample"), std::string::npos);
  }
  config.pixel_stride = 0;
  EXPECT_FALSE(config.validate().empty());
  EXPECT_THROW(WindowAligner{config}, Error);
  EXPECT_EQ(alignMethodFromName("sim3_umeyama_irls"), AlignMethod::kSim3UmeyamaIrls);
  EXPECT_THROW(alignMethodFromName("icp"), Error);
}

}  // namespace
}  // namespace carve::stream
