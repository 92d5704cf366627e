#include "carve_ros/core/loop/keyframe_descriptor.h"

#include <gtest/gtest.h>

#include <cmath>
#include <numeric>

#include <opencv2/imgproc.hpp>

#include "carve_ros/core/common/error.h"

namespace carve::loop {
namespace {

// A textured RGB image: random blocks and a few lines, deterministic per seed.
cv::Mat texturedImage(int width, int height, std::uint64_t seed) {
  cv::RNG rng(seed);
  cv::Mat small(height / 16, width / 16, CV_8UC3);
  rng.fill(small, cv::RNG::UNIFORM, 0, 256);
  cv::Mat image;
  cv::resize(small, image, cv::Size(width, height), 0, 0, cv::INTER_NEAREST);
  for (int i = 0; i < 20; ++i) {
    cv::line(image, cv::Point(rng.uniform(0, width), rng.uniform(0, height)),
             cv::Point(rng.uniform(0, width), rng.uniform(0, height)),
             cv::Scalar(rng.uniform(0, 256), rng.uniform(0, 256), rng.uniform(0, 256)), 2);
  }
  return image;
}

TEST(KeyframeDescriptorConfig, ValidateNamesTheBadFields) {
  EXPECT_EQ(KeyframeDescriptorConfig{}.validate(), "");
  KeyframeDescriptorConfig config;
  config.thumbnail_width = 4;
  config.orb_features = 2;
  const std::string why = config.validate();
  EXPECT_NE(why.find("thumbnail_width"), std::string::npos) << why;
  EXPECT_NE(why.find("orb_features"), std::string::npos) << why;
  EXPECT_THROW(KeyframeDescriptorExtractor{config}, Error);
}

TEST(KeyframeDescriptorExtractor, GlobalDescriptorIsUnitLengthAndZeroMean) {
  const KeyframeDescriptorExtractor extractor(KeyframeDescriptorConfig{});
  const auto d = extractor.compute(texturedImage(640, 480, 1));
  ASSERT_EQ(static_cast<int>(d.global.size()), KeyframeDescriptorConfig{}.globalSize());
  EXPECT_EQ(d.global.size(), 21u * 8u);
  EXPECT_NEAR(globalSimilarity(d.global, d.global), 1.0f, 1e-5f);
  EXPECT_NEAR(std::accumulate(d.global.begin(), d.global.end(), 0.0f), 0.0f, 1e-4f);
}

TEST(KeyframeDescriptorExtractor, SimilarImagesScoreAboveUnrelatedOnes) {
  const KeyframeDescriptorExtractor extractor(KeyframeDescriptorConfig{});
  const cv::Mat a = texturedImage(640, 480, 1);
  cv::Mat shifted;  // the same view a few pixels on, a little brighter
  const cv::Mat shift = (cv::Mat_<double>(2, 3) << 1, 0, 6, 0, 1, 4);
  cv::warpAffine(a, shifted, shift, a.size(), cv::INTER_LINEAR, cv::BORDER_REFLECT);
  shifted.convertTo(shifted, -1, 1.1, 5);
  const auto da = extractor.compute(a);
  const auto ds = extractor.compute(shifted);
  const auto du = extractor.compute(texturedImage(640, 480, 2));
  const float near = globalSimilarity(da.global, ds.global);
  const float far = globalSimilarity(da.global, du.global);
  EXPECT_GT(near, 0.8f);
  EXPECT_LT(far, 0.5f);
  EXPECT_GT(near, far + 0.3f);
}

TEST(KeyframeDescriptorExtractor, FeaturesAreInTheGivenImagesPixels) {
  KeyframeDescriptorConfig config;
  config.feature_width = 320;
  const KeyframeDescriptorExtractor extractor(config);
  const cv::Mat small = texturedImage(320, 240, 3);
  cv::Mat large;
  cv::resize(small, large, cv::Size(640, 480), 0, 0, cv::INTER_LINEAR);
  const auto fs = extractor.compute(small).features;
  const auto fl = extractor.compute(large).features;
  EXPECT_EQ(fl.image_width, 640);
  EXPECT_EQ(fl.image_height, 480);
  ASSERT_GT(fs.points_px.size(), 100u);
  ASSERT_EQ(fs.descriptors.rows, static_cast<int>(fs.points_px.size()));
  EXPECT_EQ(fs.descriptors.cols, 32);
  EXPECT_LE(static_cast<int>(fs.points_px.size()), config.orb_features);
  // ORB ran on the large image resized to 320 wide: its keypoints, in 640x480 pixels, lie
  // within the large image and near twice the small image's.
  int close = 0;
  for (const auto& p : fl.points_px) {
    EXPECT_GE(p.x, -0.5f);
    EXPECT_LT(p.x, 640.0f);
    EXPECT_GE(p.y, -0.5f);
    EXPECT_LT(p.y, 480.0f);
    for (const auto& q : fs.points_px) {
      if (std::hypot(p.x - (2.0f * q.x + 0.5f), p.y - (2.0f * q.y + 0.5f)) < 2.0f) {
        ++close;
        break;
      }
    }
  }
  EXPECT_GT(close, static_cast<int>(fl.points_px.size()) / 2);
  EXPECT_GT(fl.bytes(), fl.points_px.size() * 40);
}

TEST(KeyframeDescriptorExtractor, RejectsEmptyAndWrongTypeImages) {
  const KeyframeDescriptorExtractor extractor(KeyframeDescriptorConfig{});
  EXPECT_THROW(extractor.compute(cv::Mat()), Error);
  EXPECT_THROW(extractor.compute(cv::Mat(48, 64, CV_32FC1, cv::Scalar(0))), Error);
  EXPECT_NO_THROW(extractor.compute(cv::Mat(48, 64, CV_8UC1, cv::Scalar(0))));
  // A uniform image has no gradients: the zero vector, similarity 0 to anything.
  const auto flat = extractor.compute(cv::Mat(48, 64, CV_8UC3, cv::Scalar(90, 90, 90)));
  EXPECT_EQ(globalSimilarity(flat.global, flat.global), 0.0f);
  EXPECT_THROW(globalSimilarity(flat.global, std::vector<float>(3)), Error);
}

}  // namespace
}  // namespace carve::loop
