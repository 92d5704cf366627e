#include "carve_ros/core/stream/keyframe_selector.h"

#include <random>

#include <gtest/gtest.h>
#include <opencv2/imgproc.hpp>

#include "carve_ros/core/common/error.h"

namespace carve::stream {
namespace {

// A textured canvas larger than the view; a frame is a 640x480 crop at horizontal offset x.
cv::Mat canvas() {
  std::mt19937 rng(1);
  cv::Mat small(60, 120, CV_8UC3);
  cv::randu(small, cv::Scalar::all(0), cv::Scalar::all(255));
  cv::Mat big;
  cv::resize(small, big, cv::Size(1200, 600), 0, 0, cv::INTER_CUBIC);
  cv::GaussianBlur(big, big, cv::Size(5, 5), 1.5);
  return big;
}

cv::Mat view(const cv::Mat& c, double x) {
  cv::Mat M = (cv::Mat_<double>(2, 3) << 1, 0, -x, 0, 1, -50);
  cv::Mat out;
  cv::warpAffine(c, out, M, cv::Size(640, 480), cv::INTER_LINEAR);
  return out;
}

TEST(KeyframeSelector, StaticSceneOnlyMaxIntervalFires) {
  const cv::Mat c = canvas();
  KeyframeSelectorConfig config;
  config.max_interval = 10;
  KeyframeSelector selector(config);
  std::mt19937 rng(2);
  int keyframes = 0;
  for (int i = 0; i < 30; ++i) {
    cv::Mat img = view(c, 100.0);
    cv::Mat noise(img.size(), CV_8UC3);
    cv::randn(noise, cv::Scalar::all(0), cv::Scalar::all(2));
    img += noise;
    const KeyframeDecision d = selector.consider(img);
    if (d.keyframe) {
      ++keyframes;
      EXPECT_TRUE(i == 0 || d.reason == "max_interval") << i << " " << d.reason;
    } else {
      EXPECT_LT(d.disparity_px, 2.0);
      EXPECT_EQ(d.reason, "duplicate");
    }
  }
  EXPECT_EQ(keyframes, 3);  // frame 0, 10, 20
}

TEST(KeyframeSelector, MovingCameraTriggersOnDisparity) {
  const cv::Mat c = canvas();
  KeyframeSelectorConfig config;
  config.min_disparity_px = 30.0;  // at 518 width
  config.max_interval = 0;
  KeyframeSelector selector(config);
  // 640 px source: 10 px per frame = 8.1 px at 518, so every 4th frame passes 30 px.
  std::vector<int> accepted;
  for (int i = 0; i < 40; ++i) {
    const KeyframeDecision d = selector.consider(view(c, 10.0 * i));
    if (d.keyframe) {
      accepted.push_back(i);
      if (i > 0) {
        EXPECT_EQ(d.reason, "disparity");
        EXPECT_NEAR(d.disparity_px, 4 * 10.0 * 518.0 / 640.0, 3.0);
      }
    }
  }
  ASSERT_GE(accepted.size(), 9u);
  for (std::size_t j = 1; j < accepted.size(); ++j) EXPECT_EQ(accepted[j] - accepted[j - 1], 4);
}

TEST(KeyframeSelector, GateOffAcceptsEverythingAndBadInputThrows) {
  KeyframeSelectorConfig config;
  config.min_disparity_px = 0.0;
  KeyframeSelector off(config);
  EXPECT_TRUE(off.consider(cv::Mat()).keyframe);
  KeyframeSelector on(KeyframeSelectorConfig{});
  EXPECT_THROW(on.consider(cv::Mat(10, 10, CV_32FC1)), Error);
  config.analysis_width = 4;
  EXPECT_THROW(KeyframeSelector{config}, Error);
}

}  // namespace
}  // namespace carve::stream
