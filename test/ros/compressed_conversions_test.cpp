#include "carve_ros/ros/compressed_conversions.h"

#include <cmath>
#include <string>
#include <vector>

#include <gtest/gtest.h>
#include <opencv2/imgcodecs.hpp>

#include "carve_ros/core/common/error.h"

namespace carve_ros {
namespace {

sensor_msgs::CompressedImage message(const std::string& format,
                                     const std::vector<std::uint8_t>& data) {
  sensor_msgs::CompressedImage msg;
  msg.header.frame_id = "camera_color_optical_frame";
  msg.format = format;
  msg.data = data;
  return msg;
}

TEST(CompressedConversions, DecodesColourAndDepthMessages) {
  cv::Mat bgr(6, 8, CV_8UC3, cv::Scalar(10, 120, 250));
  std::vector<std::uint8_t> png;
  ASSERT_TRUE(cv::imencode(".png", bgr, png));
  const cv::Mat rgb = toRgb(message("bgr8; png compressed bgr8", png));
  ASSERT_EQ(rgb.type(), CV_8UC3);
  EXPECT_EQ(rgb.at<cv::Vec3b>(2, 3), cv::Vec3b(250, 120, 10));

  cv::Mat mm(6, 8, CV_16UC1, cv::Scalar(1500));
  std::vector<std::uint8_t> depth_png;
  ASSERT_TRUE(cv::imencode(".png", mm, depth_png));
  std::vector<std::uint8_t> payload(12, 0);  // compressedDepth header, then the PNG
  payload.insert(payload.end(), depth_png.begin(), depth_png.end());
  const cv::Mat depth = toDepthMetres(message("16UC1; compressedDepth png", payload));
  ASSERT_EQ(depth.type(), CV_32FC1);
  EXPECT_FLOAT_EQ(depth.at<float>(5, 7), 1.5f);
}

TEST(CompressedConversions, ErrorsNameTheFrameAndFormat) {
  cv::Mat bgr(6, 8, CV_8UC3, cv::Scalar(10, 120, 250));
  std::vector<std::uint8_t> jpeg;
  ASSERT_TRUE(cv::imencode(".jpg", bgr, jpeg));
  jpeg.resize(jpeg.size() / 2);
  try {
    toRgb(message("rgb8; jpeg compressed bgr8", jpeg));
    FAIL() << "no throw";
  } catch (const carve::Error& e) {
    const std::string what = e.what();
    EXPECT_NE(what.find("CompressedImage (frame 'camera_color_optical_frame', format "
                        "'rgb8; jpeg compressed bgr8'): JPEG ("),
              std::string::npos)
        << what;
    EXPECT_NE(what.find("truncated"), std::string::npos) << what;
  }
  EXPECT_THROW(toDepthMetres(message("16UC1; compressedDepth rvl", jpeg)), carve::Error);
  EXPECT_THROW(toRgb(message("bgr8; jpeg compressed bgr8", {})), carve::Error);
}

}  // namespace
}  // namespace carve_ros
