#include "carve_ros/core/stream/metric_scale.h"

#include <cmath>
#include <limits>
#include <utility>

#include <gtest/gtest.h>

#include "carve_ros/core/common/error.h"

namespace carve::stream {
namespace {

constexpr int kWidth = 128;
constexpr int kHeight = 96;
constexpr double kToChain = 0.5;  // network depth * kToChain = chain units
constexpr double kScale = 2.0;    // metres per chain unit (the truth)

// A ramp along u, so that a depth sampled one pixel off gives a different ratio.
cv::Mat networkDepth() {
  cv::Mat d(kHeight, kWidth, CV_32FC1);
  for (int v = 0; v < kHeight; ++v) {
    for (int u = 0; u < kWidth; ++u) d.at<float>(v, u) = static_cast<float>(1.0 + 0.05 * u);
  }
  return d;
}

// Metric depth of the same scene at `factor` times the source resolution: pixel x covers
// source [x / factor, (x + 1) / factor), so its centre is at source u = (x + 0.5) / factor - 0.5.
cv::Mat metricDepth(double factor) {
  const int w = static_cast<int>(kWidth * factor), h = static_cast<int>(kHeight * factor);
  cv::Mat m(h, w, CV_32FC1);
  for (int y = 0; y < h; ++y) {
    for (int x = 0; x < w; ++x) {
      const double u = (x + 0.5) / factor - 0.5;
      m.at<float>(y, x) = static_cast<float>(kScale * kToChain * (1.0 + 0.05 * u));
    }
  }
  return m;
}

engine::PreprocessInfo identityPreprocess() {
  engine::PreprocessInfo pre;
  pre.original_width = pre.resized_width = pre.network_width = kWidth;
  pre.original_height = pre.resized_height = pre.network_height = kHeight;
  return pre;
}

MetricScaleConfig depthConfig() {
  MetricScaleConfig config;
  config.mode = ScaleMode::kMetricDepth;
  config.pixel_stride = 1;
  return config;
}

Frame frameWith(const cv::Mat& depth_m) {
  Frame f;
  f.name = "test";
  f.ground_truth.depth_m = depth_m;
  return f;
}

TEST(MetricScaleEstimator, DepthMissAtTheStampIsCountedAndGivesNoScale) {
  MetricScaleEstimator estimator(depthConfig());
  const cv::Mat d = networkDepth();
  // The ROS layer found no depth image at the frame's stamp: the frame carries none.
  estimator.observeDepth(d, kToChain, identityPreprocess(), frameWith(cv::Mat()));
  estimator.observeDepth(d, kToChain, identityPreprocess(), frameWith(cv::Mat()));
  ScaleEstimate e = estimator.estimate();
  EXPECT_FALSE(e.metric);
  EXPECT_EQ(e.scale, 1.0);
  EXPECT_EQ(e.samples, 0);
  EXPECT_EQ(e.missing_references, 2u);
  EXPECT_EQ(e.unusable_references, 0u);
  // One frame with depth fixes the scale; the misses stay counted until reset().
  estimator.observeDepth(d, kToChain, identityPreprocess(), frameWith(metricDepth(1.0)));
  e = estimator.estimate();
  EXPECT_TRUE(e.metric);
  EXPECT_NEAR(e.scale, kScale, 1e-5);
  EXPECT_EQ(e.samples, 1);
  EXPECT_EQ(e.missing_references, 2u);
  estimator.reset();
  EXPECT_EQ(estimator.estimate().missing_references, 0u);
  EXPECT_FALSE(estimator.estimate().metric);
}

TEST(MetricScaleEstimator, MillimetreDepthIgnoresZeroAndSaturatedPixels) {
  MetricScaleEstimator estimator(depthConfig());
  const cv::Mat metres = metricDepth(1.0);
  cv::Mat mm(metres.size(), CV_16UC1);
  for (int v = 0; v < mm.rows; ++v) {
    for (int u = 0; u < mm.cols; ++u) {
      std::uint16_t value = static_cast<std::uint16_t>(std::lround(metres.at<float>(v, u) * 1e3));
      // Most of the image saturated (65535: beyond the sensor, or a 16-bit clip), some holes.
      if ((u + v) % 10 < 6) value = 65535;
      if ((u + v) % 10 == 6) value = 0;
      mm.at<std::uint16_t>(v, u) = value;
    }
  }
  estimator.observeDepth(networkDepth(), kToChain, identityPreprocess(), frameWith(mm));
  ScaleEstimate e = estimator.estimate();
  ASSERT_TRUE(e.metric);
  EXPECT_NEAR(e.scale, kScale, kScale * 1e-3);  // 1 mm quantisation at >= 1 m
  // All saturated: unusable, no sample.
  MetricScaleEstimator saturated(depthConfig());
  saturated.observeDepth(networkDepth(), kToChain, identityPreprocess(),
                         frameWith(cv::Mat(mm.size(), CV_16UC1, cv::Scalar(65535))));
  e = saturated.estimate();
  EXPECT_FALSE(e.metric);
  EXPECT_EQ(e.unusable_references, 1u);
  EXPECT_EQ(e.missing_references, 0u);
}

TEST(MetricScaleEstimator, FloatDepthIgnoresInvalidValuesAndOtherTypesAreRejected) {
  MetricScaleEstimator estimator(depthConfig());
  cv::Mat metres = metricDepth(1.0);
  for (int v = 0; v < metres.rows; ++v) {
    for (int u = 0; u < metres.cols; ++u) {
      float& m = metres.at<float>(v, u);
      switch ((u + 3 * v) % 8) {
        case 0:
          m = std::numeric_limits<float>::quiet_NaN();
          break;
        case 1:
          m = std::numeric_limits<float>::infinity();
          break;
        case 2:
          m = 0.0f;
          break;
        case 3:
          m = -1.0f;
          break;
        default:
          break;
      }
    }
  }
  estimator.observeDepth(networkDepth(), kToChain, identityPreprocess(), frameWith(metres));
  EXPECT_NEAR(estimator.estimate().scale, kScale, 1e-5);
  estimator.observeDepth(networkDepth(), kToChain, identityPreprocess(),
                         frameWith(cv::Mat(kHeight, kWidth, CV_8UC1, cv::Scalar(3))));
  EXPECT_EQ(estimator.estimate().unusable_references, 1u);
  EXPECT_EQ(estimator.estimate().samples, 1);
}

TEST(MetricScaleEstimator, LowerResolutionDepthIsSampledAtPixelCentres) {
  // Depth at a half and a quarter of the image's resolution (a driver's decimated depth): the
  // metric pixel containing each network pixel's centre is used, so the ramp gives no bias
  // (sampling at u / 2 rounded, as before, read ~1 source pixel to the right: +1.2 %).
  // At twice the resolution the nearest pixel is a quarter source pixel off (+0.3 % here).
  for (const auto& [factor, tolerance] :
       {std::pair{0.5, 2e-3}, std::pair{0.25, 2e-3}, std::pair{2.0, 4e-3}}) {
    MetricScaleEstimator estimator(depthConfig());
    estimator.observeDepth(networkDepth(), kToChain, identityPreprocess(),
                           frameWith(metricDepth(factor)));
    const ScaleEstimate e = estimator.estimate();
    ASSERT_TRUE(e.metric) << factor;
    EXPECT_NEAR(e.scale / kScale, 1.0, tolerance) << "depth at " << factor << "x";
  }
}

TEST(MetricScaleEstimator, NetworkResizeAndCropMapBackToTheSource) {
  // Source 256x240, resized to 128x120, centre-cropped to 128x96 (offset_y = 12).
  engine::PreprocessInfo pre;
  pre.original_width = 256;
  pre.original_height = 240;
  pre.resized_width = 128;
  pre.resized_height = 120;
  pre.network_width = kWidth;
  pre.network_height = kHeight;
  pre.offset_y = 12;
  // Source depth: a ramp along y in source pixels; the network sees rows 12..107 of the resized.
  cv::Mat source(240, 256, CV_32FC1);
  for (int y = 0; y < source.rows; ++y) {
    for (int x = 0; x < source.cols; ++x) {
      source.at<float>(y, x) = static_cast<float>(kScale * kToChain * (1.0 + 0.01 * (y + 0.5)));
    }
  }
  cv::Mat net(kHeight, kWidth, CV_32FC1);
  for (int v = 0; v < kHeight; ++v) {
    // Network row v is resized row v + 12, whose centre is at source y = (v + 12 + 0.5) * 2.
    const double y_source = (v + 12 + 0.5) * 2.0;
    for (int u = 0; u < kWidth; ++u)
      net.at<float>(v, u) = static_cast<float>(1.0 + 0.01 * y_source);
  }
  MetricScaleEstimator estimator(depthConfig());
  estimator.observeDepth(net, kToChain, pre, frameWith(source));
  ASSERT_TRUE(estimator.estimate().metric);
  EXPECT_NEAR(estimator.estimate().scale / kScale, 1.0, 5e-3);
}

TEST(MetricScaleEstimator, TooFewValidPixelsIsUnusable) {
  MetricScaleConfig config = depthConfig();
  config.min_depth_pixels = 500;
  MetricScaleEstimator estimator(config);
  cv::Mat metres(kHeight, kWidth, CV_32FC1, cv::Scalar(std::numeric_limits<float>::quiet_NaN()));
  metricDepth(1.0)(cv::Rect(0, 0, 10, 10)).copyTo(metres(cv::Rect(0, 0, 10, 10)));  // 100 valid
  estimator.observeDepth(networkDepth(), kToChain, identityPreprocess(), frameWith(metres));
  EXPECT_FALSE(estimator.estimate().metric);
  EXPECT_EQ(estimator.estimate().unusable_references, 1u);
}

MetricScaleConfig trajectoryConfig() {
  MetricScaleConfig config;
  config.mode = ScaleMode::kExternalTrajectory;
  config.min_baseline_m = 0.05;
  return config;
}

Eigen::Isometry3d at(const Eigen::Vector3d& p) {
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.translation() = p;
  return T;
}

// External = S_E_W(chain): scale kScale, a rotation and an offset.
geometry::Sim3 truthS_E_W() {
  geometry::Sim3 S;
  S.scale = kScale;
  S.R = Eigen::AngleAxisd(0.7, Eigen::Vector3d(1, 2, 3).normalized()).toRotationMatrix();
  S.t = Eigen::Vector3d(1.0, -2.0, 0.5);
  return S;
}

TEST(MetricScaleEstimator, TrajectoryNeedsABaselineBeforeUmeyama) {
  const geometry::Sim3 S = truthS_E_W();
  MetricScaleEstimator estimator(trajectoryConfig());
  // Jitter of ~1 cm (external) around one place: below min_baseline_m, no estimate (Umeyama
  // would fit the noise).
  const Eigen::Vector3d jitter[] = {{0.002, 0, 0}, {0, 0.004, 0}, {0, 0, 0.003}, {0.003, 0.002, 0}};
  for (const auto& j : jitter) estimator.observeExternalPose(at(j), at(S * j));
  ScaleEstimate e = estimator.estimate();
  EXPECT_FALSE(e.metric);
  EXPECT_EQ(e.scale, 1.0);
  // Then a real path: exact scale and transform.
  for (int i = 0; i < 10; ++i) {
    const Eigen::Vector3d p(0.1 * i, 0.05 * std::sin(i), 0.02 * i * i);
    estimator.observeExternalPose(at(p), at(S * p));
  }
  e = estimator.estimate();
  ASSERT_TRUE(e.metric);
  EXPECT_NEAR(e.scale, kScale, 1e-9);
  EXPECT_TRUE(e.S_E_W.R.isApprox(S.R, 1e-9));
  EXPECT_EQ(e.samples, 14);
}

TEST(MetricScaleEstimator, StraightLinePathStillGivesTheScale) {
  // A robot driving down a corridor: collinear centres leave Umeyama's rotation about the line
  // undetermined (it returns nothing), but the scale along the line is well defined.
  const geometry::Sim3 S = truthS_E_W();
  MetricScaleEstimator estimator(trajectoryConfig());
  const Eigen::Vector3d dir = Eigen::Vector3d(0.3, -0.2, 0.9).normalized();
  for (int i = 0; i < 8; ++i) {
    const Eigen::Vector3d p = 0.05 * i * dir + Eigen::Vector3d(0.1, 0.2, 0.3);
    estimator.observeExternalPose(at(p), at(S * p));
  }
  const ScaleEstimate e = estimator.estimate();
  ASSERT_TRUE(e.metric);
  EXPECT_NEAR(e.scale, kScale, 1e-9);
  // The fitted transform maps the chain's line onto the external one.
  for (int i = 0; i < 8; ++i) {
    const Eigen::Vector3d p = 0.05 * i * dir + Eigen::Vector3d(0.1, 0.2, 0.3);
    EXPECT_LT((e.S_E_W * p - S * p).norm(), 1e-9);
  }
}

TEST(MetricScaleEstimator, StaticChainOrMissingPosesGiveNoScale) {
  MetricScaleEstimator estimator(trajectoryConfig());
  // The chain thinks the camera stands still while the external one moves: no finite scale.
  for (int i = 0; i < 6; ++i) {
    estimator.observeExternalPose(at(Eigen::Vector3d(1, 1, 1)), at(Eigen::Vector3d(0.2 * i, 0, 0)));
  }
  ScaleEstimate e = estimator.estimate();
  EXPECT_FALSE(e.metric);
  EXPECT_TRUE(std::isfinite(e.scale));
  // Frames without an external pose are counted; NaN poses are unusable.
  Frame without;
  estimator.observePose(Eigen::Isometry3d::Identity(), without);
  estimator.observeExternalPose(at(Eigen::Vector3d(std::nan(""), 0, 0)),
                                at(Eigen::Vector3d::Zero()));
  e = estimator.estimate();
  EXPECT_EQ(e.missing_references, 1u);
  EXPECT_EQ(e.unusable_references, 1u);
  EXPECT_EQ(e.samples, 0);
}

TEST(MetricScaleEstimator, KeepsAtMostMaxSamples) {
  MetricScaleConfig config = depthConfig();
  config.max_samples = 5;
  config.pixel_stride = 8;
  config.min_depth_pixels = 10;
  MetricScaleEstimator estimator(config);
  for (int i = 0; i < 12; ++i) {
    estimator.observeDepth(networkDepth(), kToChain, identityPreprocess(),
                           frameWith(metricDepth(1.0)));
  }
  EXPECT_EQ(estimator.estimate().samples, 5);
  // The other modes ignore references.
  MetricScaleConfig fixed;
  fixed.mode = ScaleMode::kFixed;
  fixed.fixed_scale = 0.25;
  MetricScaleEstimator f(fixed);
  f.observeDepth(networkDepth(), kToChain, identityPreprocess(), frameWith(cv::Mat()));
  EXPECT_EQ(f.estimate().scale, 0.25);
  EXPECT_TRUE(f.estimate().metric);
  EXPECT_EQ(f.estimate().missing_references, 0u);
  MetricScaleConfig bad;
  bad.max_samples = 2;
  EXPECT_FALSE(bad.validate().empty());
  EXPECT_THROW(MetricScaleEstimator{bad}, Error);
}

}  // namespace
}  // namespace carve::stream
