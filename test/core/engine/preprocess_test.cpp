#include "carve_ros/core/engine/preprocess.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <filesystem>

#include "carve_ros/core/common/error.h"
#include "carve_ros/core/engine/safetensors.h"
#include "test_support.h"

namespace carve::engine {
namespace {

TEST(Preprocess, PythonRounding) {
  EXPECT_EQ(roundHalfEven(0.5), 0);
  EXPECT_EQ(roundHalfEven(1.5), 2);
  EXPECT_EQ(roundHalfEven(2.5), 2);
  EXPECT_EQ(roundHalfEven(27.75), 28);
  EXPECT_EQ(roundHalfEven(2.4999), 2);
}

TEST(Preprocess, CropHeightRoundsHalfToEven) {
  // 35 * (518 / 518) / 14 = 2.5 -> 2 (Python), not 3.
  const auto out = preprocessImage(cv::Mat(35, 518, CV_8UC3, cv::Scalar(10, 20, 30)));
  EXPECT_EQ(out.rgb.cols, 518);
  EXPECT_EQ(out.rgb.rows, 28);
  EXPECT_EQ(out.rgb.at<cv::Vec3b>(5, 5), cv::Vec3b(10, 20, 30));  // constant stays constant
}

TEST(Preprocess, CropLandscapeAndTall) {
  const auto landscape = preprocessImage(cv::Mat(480, 640, CV_8UC3, cv::Scalar::all(7)));
  EXPECT_EQ(landscape.info.resized_width, 518);
  EXPECT_EQ(landscape.info.resized_height, 392);
  EXPECT_EQ(landscape.rgb.size(), cv::Size(518, 392));
  EXPECT_EQ(landscape.info.offset_y, 0.0);

  const auto tall = preprocessImage(cv::Mat(640, 480, CV_8UC3, cv::Scalar::all(7)));
  EXPECT_EQ(tall.info.resized_height, 686);  // round(49.33) * 14
  EXPECT_EQ(tall.rgb.size(), cv::Size(518, 518));
  EXPECT_EQ(tall.info.offset_y, 84.0);  // (686 - 518) / 2
  EXPECT_EQ(tall.info.original_width, 480);
  EXPECT_EQ(tall.info.original_height, 640);
}

TEST(Preprocess, PadModeGeometry) {
  PreprocessConfig config;
  config.mode = preprocessModeFromString("pad");
  const auto portrait = preprocessImage(cv::Mat(640, 480, CV_8UC3, cv::Scalar::all(0)), config);
  EXPECT_EQ(portrait.info.resized_width, 392);
  EXPECT_EQ(portrait.info.resized_height, 518);
  EXPECT_EQ(portrait.rgb.size(), cv::Size(518, 518));
  EXPECT_EQ(portrait.info.offset_x, -63.0);
  EXPECT_EQ(portrait.info.offset_y, 0.0);
  EXPECT_EQ(portrait.rgb.at<cv::Vec3b>(100, 62), cv::Vec3b(255, 255, 255));  // pad is white
  EXPECT_EQ(portrait.rgb.at<cv::Vec3b>(100, 63), cv::Vec3b(0, 0, 0));
  EXPECT_EQ(portrait.rgb.at<cv::Vec3b>(100, 63 + 391), cv::Vec3b(0, 0, 0));
  EXPECT_EQ(portrait.rgb.at<cv::Vec3b>(100, 63 + 392), cv::Vec3b(255, 255, 255));

  const auto landscape = preprocessImage(cv::Mat(480, 640, CV_8UC3, cv::Scalar::all(0)), config);
  EXPECT_EQ(landscape.rgb.size(), cv::Size(518, 518));
  EXPECT_EQ(landscape.info.offset_y, -63.0);
  EXPECT_EQ(landscape.rgb.at<cv::Vec3b>(62, 10), cv::Vec3b(255, 255, 255));
  EXPECT_EQ(landscape.rgb.at<cv::Vec3b>(63, 10), cv::Vec3b(0, 0, 0));
  EXPECT_THROW(preprocessModeFromString("stretch"), Error);
}

TEST(Preprocess, MixedSizesArePaddedWhiteToTheLargest) {
  const auto out = preprocessImages({cv::Mat(480, 640, CV_8UC3, cv::Scalar::all(0)),
                                     cv::Mat(640, 480, CV_8UC3, cv::Scalar::all(0))});
  ASSERT_EQ(out.size(), 2u);
  EXPECT_EQ(out[0].rgb.size(), cv::Size(518, 518));
  EXPECT_EQ(out[0].info.offset_y, -63.0);  // (518 - 392) / 2
  EXPECT_EQ(out[0].rgb.at<cv::Vec3b>(0, 0), cv::Vec3b(255, 255, 255));
  EXPECT_EQ(out[1].info.offset_y, 84.0);
  EXPECT_THROW(preprocessImages({}), Error);
}

TEST(Preprocess, AlphaCompositedOnWhite) {
  cv::Mat rgba(2, 2, CV_8UC4);
  rgba.at<cv::Vec4b>(0, 0) = {0, 0, 0, 0};       // transparent -> white
  rgba.at<cv::Vec4b>(0, 1) = {10, 20, 30, 255};  // opaque -> itself
  rgba.at<cv::Vec4b>(1, 0) = {0, 0, 0, 128};     // half black on white -> 127
  rgba.at<cv::Vec4b>(1, 1) = {200, 100, 0, 64};
  const cv::Mat rgb = toRgb8(rgba);
  EXPECT_EQ(rgb.at<cv::Vec3b>(0, 0), cv::Vec3b(255, 255, 255));
  EXPECT_EQ(rgb.at<cv::Vec3b>(0, 1), cv::Vec3b(10, 20, 30));
  EXPECT_EQ(rgb.at<cv::Vec3b>(1, 0), cv::Vec3b(127, 127, 127));
  for (int c = 0; c < 3; ++c) {  // within one level of the exact blend
    const double exact = (rgba.at<cv::Vec4b>(1, 1)[c] * 64 + 255.0 * 191) / 255.0;
    EXPECT_NEAR(rgb.at<cv::Vec3b>(1, 1)[c], exact, 1.0);
  }
}

TEST(Preprocess, GreyAndSixteenBit) {
  const cv::Mat grey(1, 1, CV_8UC1, cv::Scalar(77));
  EXPECT_EQ(toRgb8(grey).at<cv::Vec3b>(0, 0), cv::Vec3b(77, 77, 77));
  cv::Mat deep(1, 2, CV_16UC1);
  deep.at<std::uint16_t>(0, 0) = 100;
  deep.at<std::uint16_t>(0, 1) = 40000;  // PIL saturates
  const cv::Mat rgb = toRgb8(deep);
  EXPECT_EQ(rgb.at<cv::Vec3b>(0, 0), cv::Vec3b(100, 100, 100));
  EXPECT_EQ(rgb.at<cv::Vec3b>(0, 1), cv::Vec3b(255, 255, 255));
  EXPECT_THROW(toRgb8(cv::Mat(2, 2, CV_32FC1)), Error);
}

TEST(Preprocess, ResizeProperties) {
  cv::Mat ramp(20, 40, CV_8UC1);
  for (int y = 0; y < ramp.rows; ++y) {
    for (int x = 0; x < ramp.cols; ++x) ramp.at<std::uint8_t>(y, x) = static_cast<uint8_t>(x * 6);
  }
  const cv::Mat same = resizeBicubicPil(ramp, 40, 20);
  EXPECT_EQ(cv::norm(same, ramp, cv::NORM_INF), 0.0);
  const cv::Mat half = resizeBicubicPil(ramp, 20, 10);
  EXPECT_EQ(half.size(), cv::Size(20, 10));
  // Downscaling a linear ramp by 2 averages pairs: interior samples land on the midpoints.
  for (int x = 3; x < 17; ++x) EXPECT_NEAR(half.at<std::uint8_t>(5, x), x * 12 + 3, 1) << x;
}

TEST(Preprocess, FixtureParity) {
  CARVE_REQUIRE_SHARED(dir, "fixtures/vggt_tiny");
  std::vector<cv::Mat> images;
  for (const char* name : {"000.png", "001.png", "002.png"}) {
    images.push_back(loadImageRgb((dir / "images" / name).string()));
  }
  const auto out = preprocessImages(images);
  const auto file = SafetensorsFile::open((dir / "inputs.safetensors").string());
  const TensorView& expected = file.tensor("images");
  ASSERT_EQ(expected.shape, (std::vector<std::int64_t>{3, 3, 392, 518}));
  const auto* ref = static_cast<const float*>(expected.data);
  double max_error = 0.0;
  std::size_t differing = 0;
  for (int s = 0; s < 3; ++s) {
    ASSERT_EQ(out[s].rgb.size(), cv::Size(518, 392));
    for (int c = 0; c < 3; ++c) {
      for (int y = 0; y < 392; ++y) {
        for (int x = 0; x < 518; ++x) {
          const float got = out[s].rgb.at<cv::Vec3b>(y, x)[c] / 255.0f;
          const float want = ref[((s * 3 + c) * 392 + y) * 518 + x];
          const double error = std::abs(static_cast<double>(got) - want);
          differing += error > 0.0;
          max_error = std::max(max_error, error);
        }
      }
    }
  }
  std::cout << "preprocess parity: max |error| = " << max_error << " (" << differing
            << " values differ)\n";
  EXPECT_LE(max_error, 1.0 / 255.0 + 1e-7);
  EXPECT_EQ(differing, 0u) << "aim: bit-exact with PIL";
}

}  // namespace
}  // namespace carve::engine
