#include "carve_ros/core/stream/frame_output_builder.h"

#include "carve_ros/core/stream/frame_output_reference.h"

#include <cmath>
#include <cstring>
#include <limits>
#include <random>
#include <vector>

#include <gtest/gtest.h>

#include <opencv2/imgproc.hpp>

#include "carve_ros/core/common/error.h"
#include "carve_ros/core/geometry/depth_consistency.h"
#include "carve_ros/core/geometry/rotation.h"
#include "carve_ros/core/geometry/unprojection.h"
#include "carve_ros/core/geometry/weighted_median.h"

namespace carve::stream {
namespace {

// 640x480 source -> resize to 518x389 (scale 0.809) -> crop rows to 518x378 (offset 5.5 px).
engine::FramePrediction croppedPrediction() {
  engine::FramePrediction p;
  p.preprocess = {640, 480, 518, 389, 518, 378, 0.0, 5.5};
  const double s = 518.0 / 640.0;
  const geometry::PinholeCamera original{585, 585, 320, 240, 640, 480};
  p.camera = geometry::PinholeCamera{
      585 * s, 585 * (389.0 / 480.0), 320 * s, 240 * (389.0 / 480.0) - 5.5, 518, 378};
  p.depth = cv::Mat(378, 518, CV_32FC1, cv::Scalar(2.0f));
  p.depth.at<float>(100, 200) = 3.0f;
  p.depth_conf = cv::Mat(378, 518, CV_32FC1, cv::Scalar(2.0f));
  p.depth_conf(cv::Rect(0, 0, 518, 38)).setTo(1.0f);  // the least confident tenth
  p.T_C_W.leftCols<3>().setIdentity();
  p.world_points = geometry::unprojectDepth(p.depth, p.camera);
  p.world_points.at<cv::Vec3f>(300, 300)[2] += 1.0f;  // point head disagrees here
  (void)original;
  return p;
}

TEST(FrameOutputBuilder, NetworkResolutionMasksAndScales) {
  FrameOutputConfig config;
  config.confidence_threshold = 15.0;  // percentile: the conf-1 band (10%) is below it
  const FrameOutputBuilder builder(config);
  Frame frame;
  frame.rgb = cv::Mat(480, 640, CV_8UC3, cv::Scalar(10, 20, 30));
  ScaleEstimate scale;
  scale.mode = ScaleMode::kFixed;
  scale.scale = 2.0;
  scale.metric = true;
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.translation() = Eigen::Vector3d(1, 2, 3);
  const FrameOutput out = builder.build(frame, croppedPrediction(), T, 0.5, scale);
  EXPECT_EQ(out.depth.size(), cv::Size(518, 378));
  EXPECT_FLOAT_EQ(out.depth.at<float>(200, 10), 2.0f * 0.5f * 2.0f);
  EXPECT_LT((out.T_W_C.translation() - Eigen::Vector3d(2, 4, 6)).norm(), 1e-12);
  EXPECT_EQ(out.mask.at<std::uint8_t>(300, 300), 0);
  EXPECT_EQ(out.consistency.at<std::uint8_t>(300, 300), 0);
  EXPECT_TRUE(std::isnan(out.depth.at<float>(300, 300)));
  EXPECT_EQ(out.mask.at<std::uint8_t>(10, 10), 0);  // low confidence
  EXPECT_EQ(out.mask.at<std::uint8_t>(200, 10), 255);
  EXPECT_EQ(out.rgb.size(), cv::Size(518, 378));
  EXPECT_EQ(out.rgb.at<cv::Vec3b>(100, 100), cv::Vec3b(10, 20, 30));
  EXPECT_EQ(out.scale.mode, ScaleMode::kFixed);
}

TEST(FrameOutputBuilder, OriginalResolutionUndoesCropAndResize) {
  FrameOutputConfig config;
  config.resolution = DepthResolution::kOriginal;
  config.confidence_threshold = 0.0;
  const FrameOutputBuilder builder(config);
  const auto p = croppedPrediction();
  const FrameOutput out = builder.build(Frame{}, p, Eigen::Isometry3d::Identity(), 1.0, {});
  EXPECT_EQ(out.depth.size(), cv::Size(640, 480));
  EXPECT_EQ(out.camera.width, 640);
  EXPECT_NEAR(out.camera.fx, 585.0, 1e-9);
  EXPECT_NEAR(out.camera.fy, 585.0, 1e-9);
  EXPECT_NEAR(out.camera.cx, 320.0, 1e-9);
  EXPECT_NEAR(out.camera.cy, 240.0, 1e-9);
  // Network pixel (200, 100) <- original ((200) / s, (100 + 5.5) / sy).
  const int x = static_cast<int>(std::lround(200 / (518.0 / 640.0)));
  const int y = static_cast<int>(std::lround((100 + 5.5) / (389.0 / 480.0)));
  EXPECT_FLOAT_EQ(out.depth.at<float>(y, x), 3.0f);
  // Rows outside the crop have no depth.
  EXPECT_TRUE(std::isnan(out.depth.at<float>(1, 320)));
  EXPECT_TRUE(std::isnan(out.depth.at<float>(479, 320)));
}

// The builder reuses its output images once nobody holds them: an output still held (by a
// publisher queue, a keyframe store) must keep its pixels while later frames are built.
TEST(FrameOutputBuilder, AHeldOutputKeepsItsPixelsWhileLaterFramesAreBuilt) {
  for (const DepthResolution resolution : {DepthResolution::kNetwork, DepthResolution::kOriginal}) {
    FrameOutputConfig config;
    config.resolution = resolution;
    config.confidence_threshold = 0.0;
    const FrameOutputBuilder builder(config);
    Frame frame;
    frame.rgb = cv::Mat(480, 640, CV_8UC3, cv::Scalar(10, 20, 30));
    const FrameOutput held =
        builder.build(frame, croppedPrediction(), Eigen::Isometry3d::Identity(), 1.0, {});
    const cv::Mat depth = held.depth.clone(), rgb = held.rgb.clone(), mask = held.mask.clone();
    for (int i = 0; i < 4; ++i) {
      auto p = croppedPrediction();
      p.depth.setTo(5.0f + i);
      frame.rgb = cv::Mat(480, 640, CV_8UC3, cv::Scalar(100 + i, 0, 0));  // a new input image
      const FrameOutput later = builder.build(frame, p, Eigen::Isometry3d::Identity(), 1.0, {});
      EXPECT_NE(later.depth.data, held.depth.data);
      EXPECT_NE(later.rgb.data, held.rgb.data);
    }
    EXPECT_EQ(cv::norm(held.depth, depth, cv::NORM_INF | cv::NORM_RELATIVE), 0.0);
    EXPECT_EQ(cv::norm(held.rgb, rgb, cv::NORM_INF), 0.0);
    EXPECT_EQ(cv::norm(held.mask, mask, cv::NORM_INF), 0.0);
  }
}

// Original resolution samples the network maps by a per-row/per-column table: the same as
// OpenCV's nearest-neighbour remap of the crop-and-resize.
TEST(FrameOutputBuilder, OriginalResolutionMatchesANearestNeighbourRemap) {
  FrameOutputConfig config;
  config.resolution = DepthResolution::kOriginal;
  config.confidence_threshold = 0.0;
  const FrameOutputBuilder builder(config);
  auto p = croppedPrediction();
  for (int v = 0; v < p.depth.rows; ++v)
    for (int u = 0; u < p.depth.cols; ++u) p.depth.at<float>(v, u) = 1.0f + 0.001f * u + 0.01f * v;
  p.world_points = geometry::unprojectDepth(p.depth, p.camera);
  const FrameOutput out = builder.build(Frame{}, p, Eigen::Isometry3d::Identity(), 1.0, {});
  const double sx = 518.0 / 640.0, sy = 389.0 / 480.0;
  int compared = 0;
  for (int y = 0; y < 480; y += 7) {
    for (int x = 0; x < 640; x += 7) {
      const float expected_u = static_cast<float>(x * sx),
                  expected_v = static_cast<float>(y * sy - 5.5);
      const int u = static_cast<int>(std::lround(expected_u)),
                v = static_cast<int>(std::lround(expected_v));
      if (u < 1 || v < 1 || u >= 517 || v >= 377) continue;  // rounding ties at the border
      if (std::abs(expected_u - std::floor(expected_u) - 0.5f) < 0.01f ||
          std::abs(expected_v - std::floor(expected_v) - 0.5f) < 0.01f)
        continue;  // exactly between two pixels: either is nearest
      EXPECT_FLOAT_EQ(out.depth.at<float>(y, x), p.depth.at<float>(v, u)) << x << "," << y;
      ++compared;
    }
  }
  EXPECT_GT(compared, 4000);
}

// A window frame with everything the output pass must handle: holes (NaN, 0, negative and
// infinite depth), non-finite confidences, point-head values on both sides of the consistency
// tolerance and NaN ones, a posed camera, a width that is no multiple of four.
engine::FramePrediction awkwardPrediction(std::uint32_t seed, float conf_lo, float conf_hi) {
  engine::FramePrediction p = croppedPrediction();
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> depth(0.5f, 6.0f), conf(conf_lo, conf_hi), off(0.9f, 1.1f),
      unit(-1.0f, 1.0f);
  const float kNaN = std::numeric_limits<float>::quiet_NaN();
  const float kInf = std::numeric_limits<float>::infinity();
  for (int v = 0; v < p.depth.rows; ++v) {
    for (int u = 0; u < p.depth.cols; ++u) {
      const std::uint32_t r = rng() % 100;
      p.depth.at<float>(v, u) = r == 0   ? kNaN
                                : r == 1 ? 0.0f
                                : r == 2 ? -1.0f
                                : r == 3 ? kInf
                                         : depth(rng);
      p.depth_conf.at<float>(v, u) = r == 4 ? kNaN : r == 5 ? kInf : conf(rng);
    }
  }
  Eigen::Isometry3d T_W_C = Eigen::Isometry3d::Identity();
  T_W_C.linear() = geometry::rotationFromAxisAngle(Eigen::Vector3d(0.2, -0.4, 0.1));
  T_W_C.translation() = Eigen::Vector3d(0.5, -0.3, 1.2);
  p.T_C_W = geometry::cameraFromWorldFromPose(T_W_C);
  p.world_points = geometry::unprojectDepth(p.depth, p.camera, T_W_C);
  for (int v = 0; v < p.depth.rows; ++v) {
    for (int u = 0; u < p.depth.cols; ++u) {
      cv::Vec3f& b = p.world_points.at<cv::Vec3f>(v, u);
      const float d = p.depth.at<float>(v, u);
      if (!geometry::validDepth(d)) {
        b = cv::Vec3f(unit(rng), unit(rng), unit(rng));
        continue;
      }
      // Moved by 0.9-1.1 times the 5 % tolerance: about half the pixels agree.
      Eigen::Vector3f dir(unit(rng), unit(rng), unit(rng));
      dir.normalize();
      for (int c = 0; c < 3; ++c) b[c] += dir[c] * off(rng) * 0.05f * d;
      if (rng() % 200 == 0) b[rng() % 3] = kNaN;
    }
  }
  return p;
}

// The builder fuses these into two passes (four pixels at a time, a bucketed percentile, a
// lane-parallel confidence sum); what it publishes must stay the straightforward result, byte
// for byte, for every configuration.
TEST(FrameOutputBuilder, PublishesExactlyTheStraightforwardResult) {
  Frame frame;
  frame.rgb = cv::Mat(480, 640, CV_8UC3);
  cv::randu(frame.rgb, 0, 256);
  struct Case {
    const char* name;
    FrameOutputConfig config;
    float conf_lo, conf_hi;  // (1e-3, 1e6): fine fractions whose lane sums could round
    bool points;
  };
  std::vector<Case> cases(7);
  cases[0] = {"default", {}, 1.0f, 10.0f, true};
  cases[1] = {"absolute", {}, 1.0f, 10.0f, true};
  cases[1].config.threshold_mode = ConfidenceThreshold::kAbsolute;
  cases[1].config.confidence_threshold = 4.5;
  cases[2] = {"no consistency, unmasked depth", {}, 1.0f, 10.0f, true};
  cases[2].config.use_consistency = false;
  cases[2].config.mask_depth = false;
  cases[3] = {"no point head", {}, 1.0f, 10.0f, false};
  cases[4] = {"wide confidences", {}, 1e-3f, 1e6f, true};
  cases[4].config.confidence_threshold = 55.0;
  cases[5] = {"percentile 0", {}, 1.0f, 10.0f, true};
  cases[5].config.confidence_threshold = 0.0;
  cases[6] = {"percentile 99.9", {}, 1.0f, 3.0f, true};
  cases[6].config.confidence_threshold = 99.9;
  for (const Case& c : cases) {
    SCOPED_TRACE(c.name);
    const FrameOutputBuilder builder(c.config);
    ScaleEstimate scale;
    scale.scale = 1.7;
    for (std::uint32_t seed = 1; seed <= 3; ++seed) {
      engine::FramePrediction p = awkwardPrediction(seed, c.conf_lo, c.conf_hi);
      if (!c.points) p.world_points = cv::Mat();
      const FrameOutput out = builder.build(frame, p, Eigen::Isometry3d::Identity(), 0.6, scale);
      const ReferenceFrameOutput s =
          referenceFrameOutput(frame, p, c.config, static_cast<float>(0.6 * scale.scale));
      EXPECT_EQ(out.confidence_threshold, s.threshold);
      EXPECT_EQ(out.mean_confidence, s.mean_confidence);
      EXPECT_EQ(out.consistent_fraction, s.consistent_fraction);
      EXPECT_TRUE(sameBytes(out.consistency, s.consistency));
      EXPECT_TRUE(sameBytes(out.mask, s.mask));
      EXPECT_TRUE(sameBytes(out.depth, s.depth));
      EXPECT_TRUE(sameBytes(out.rgb, s.rgb));
      EXPECT_TRUE(sameBytes(out.confidence, p.depth_conf));
      // Not a degenerate case: both kinds of pixel are there.
      EXPECT_GT(cv::countNonZero(out.mask), 20);
      EXPECT_LT(cv::countNonZero(out.mask), out.mask.rows * out.mask.cols - 1000);
    }
  }
}

TEST(FrameOutputBuilder, RejectsBadConfig) {
  FrameOutputConfig config;
  config.confidence_threshold = 100.0;
  EXPECT_THROW(FrameOutputBuilder{config}, Error);
  EXPECT_EQ(depthResolutionFromName("original"), DepthResolution::kOriginal);
  EXPECT_THROW(confidenceThresholdFromName("median"), Error);
}

}  // namespace
}  // namespace carve::stream
