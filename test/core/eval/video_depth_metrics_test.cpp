#include "carve_ros/core/eval/video_depth_metrics.h"

#include <cmath>
#include <filesystem>
#include <random>

#include <gtest/gtest.h>
#include <opencv2/imgcodecs.hpp>

#include "carve_ros/core/common/error.h"

namespace carve::eval {
namespace {

cv::Mat map(std::initializer_list<float> values, int rows, int cols) {
  cv::Mat m(rows, cols, CV_32FC1);
  auto it = values.begin();
  for (int y = 0; y < rows; ++y) {
    for (int x = 0; x < cols; ++x) m.at<float>(y, x) = *it++;
  }
  return m;
}

TEST(VideoDepth, SequenceScaleAndNoAlignmentHandComputed) {
  // gt [[1, 2], [4, 0 (invalid)]], pred = 2 gt except the invalid pixel.
  const cv::Mat gt = map({1, 2, 4, 0}, 2, 2);
  const cv::Mat pred = map({2, 4, 8, 5}, 2, 2);
  const auto seq = evaluateDepth({gt}, {pred}, DepthAlignment::kSequence);
  EXPECT_NEAR(seq.scale, 0.5, 1e-12);
  EXPECT_NEAR(seq.abs_rel, 0.0, 1e-12);
  EXPECT_DOUBLE_EQ(seq.delta1, 1.0);
  EXPECT_EQ(seq.pixels, 3u);
  EXPECT_EQ(seq.frames, 1u);
  // No scale: every |2d - d| / d = 1, and max ratio 2 >= 1.25 -> delta1 0.
  const auto none = evaluateDepth({gt}, {pred}, DepthAlignment::kNone);
  EXPECT_NEAR(none.abs_rel, 1.0, 1e-12);
  EXPECT_DOUBLE_EQ(none.delta1, 0.0);
}

TEST(VideoDepth, OneScalePerSequenceVersusPerFrame) {
  // Frame A: gt 1, pred 2; frame B: gt 1, pred 1. Ratios {0.5, 0.5, 1, 1}: median 0.75.
  // Sequence: A -> 1.5 (rel 0.5), B -> 0.75 (rel 0.25): abs_rel (2*0.5 + 2*0.25) / 4 = 0.375;
  // ratios 1.5 and 1.333 both >= 1.25 -> delta1 0. Per frame: exact.
  const std::vector<cv::Mat> gt = {map({1, 1}, 1, 2), map({1, 1}, 1, 2)};
  const std::vector<cv::Mat> pred = {map({2, 2}, 1, 2), map({1, 1}, 1, 2)};
  const auto seq = evaluateDepth(gt, pred, DepthAlignment::kSequence);
  EXPECT_NEAR(seq.scale, 0.75, 1e-12);
  EXPECT_NEAR(seq.abs_rel, 0.375, 1e-7);
  EXPECT_DOUBLE_EQ(seq.delta1, 0.0);
  const auto frame = evaluateDepth(gt, pred, DepthAlignment::kFrame);
  EXPECT_NEAR(frame.abs_rel, 0.0, 1e-12);
  EXPECT_DOUBLE_EQ(frame.delta1, 1.0);
  EXPECT_EQ(frame.pixels, 4u);
}

TEST(VideoDepth, Delta1ThresholdAndNaN) {
  // Ratios 1.2 (inlier), 1.3 (outlier), NaN pred (skipped): delta1 1/2,
  // abs_rel (0.2 + 0.3) / 2 = 0.25.
  const cv::Mat gt = map({1, 1, 1}, 1, 3);
  const cv::Mat pred = map({1.2f, 1.3f, NAN}, 1, 3);
  const auto r = evaluateDepth({gt}, {pred}, DepthAlignment::kNone);
  EXPECT_EQ(r.pixels, 2u);
  EXPECT_DOUBLE_EQ(r.delta1, 0.5);
  EXPECT_NEAR(r.abs_rel, 0.25, 1e-6);
}

TEST(VideoDepth, ResizesPredictionToGroundTruth) {
  const cv::Mat gt(4, 4, CV_32FC1, cv::Scalar(2.0f));
  const cv::Mat pred(2, 2, CV_32FC1, cv::Scalar(1.0f));
  const auto r = evaluateDepth({gt}, {pred}, DepthAlignment::kSequence);
  EXPECT_EQ(r.pixels, 16u);
  EXPECT_NEAR(r.scale, 2.0, 1e-12);
}

TEST(VideoDepth, RejectsMismatchAndNoValidPixel) {
  const cv::Mat zero(2, 2, CV_32FC1, cv::Scalar(0.0f));
  EXPECT_THROW(evaluateDepth({zero}, {zero}), Error);
  EXPECT_THROW(evaluateDepth({zero, zero}, {zero}), Error);
  EXPECT_THROW(parseDepthAlignment("median"), Error);
}

TEST(VideoDepth, FoldersMatchByNameAcrossFormats) {
  std::random_device rd;
  const auto root =
      std::filesystem::temp_directory_path() / ("carve_depth_" + std::to_string(rd()));
  std::filesystem::create_directories(root / "gt");
  std::filesystem::create_directories(root / "pred");
  for (int i = 0; i < 3; ++i) {
    const std::string stem = "00000" + std::to_string(i);
    cv::Mat mm(3, 4, CV_16UC1, cv::Scalar(1000 * (i + 1)));
    mm.at<std::uint16_t>(0, 0) = 0;
    cv::imwrite((root / "gt" / (stem + ".png")).string(), mm);
    if (i == 2) continue;  // one ground-truth frame without a prediction
    cv::Mat m(3, 4, CV_32FC1, cv::Scalar(0.5f * (i + 1)));  // half the truth
    cv::imwrite((root / "pred" / (stem + ".tiff")).string(), m);
  }
  const auto r = evaluateDepthFolders(root / "gt", root / "pred", DepthAlignment::kSequence);
  EXPECT_EQ(r.metrics.frames, 2u);
  EXPECT_EQ(r.unmatched_gt, 1u);
  EXPECT_EQ(r.metrics.pixels, 2u * 11u);
  EXPECT_NEAR(r.metrics.scale, 2.0, 1e-6);
  EXPECT_NEAR(r.metrics.abs_rel, 0.0, 1e-6);
  // 16-bit PNG in millimetres reads as metres.
  const cv::Mat d = readDepthFile(root / "gt" / "000001.png");
  EXPECT_FLOAT_EQ(d.at<float>(1, 1), 2.0f);
  EXPECT_THROW(evaluateDepthFolders(root / "gt", root / "missing"), Error);
  EXPECT_THROW(evaluateDepthFolders(root / "pred", root / "empty"), Error);
  std::filesystem::create_directories(root / "other");
  cv::imwrite((root / "other" / "x.png").string(), cv::Mat(2, 2, CV_16UC1, cv::Scalar(1)));
  EXPECT_THROW(evaluateDepthFolders(root / "gt", root / "other"), Error);  // nothing matches
  cv::imwrite((root / "other" / "c.png").string(), cv::Mat(2, 2, CV_8UC3, cv::Scalar(1, 2, 3)));
  EXPECT_THROW(readDepthFile(root / "other" / "c.png"), Error);  // 8-bit colour
  std::filesystem::remove_all(root);
}

}  // namespace
}  // namespace carve::eval
