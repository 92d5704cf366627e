#include "../../../src/core/dataset/internal/ros_messages.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <limits>
#include <string>
#include <vector>

#include "bag_writer.h"
#include "carve_ros/core/common/error.h"

namespace carve::dataset::internal {
namespace {

using test::BagWriter;

std::vector<std::uint8_t> bytes(const BagWriter::Bytes& message) {
  return std::vector<std::uint8_t>(message.begin(), message.end());
}

// The carve::Error message of decodeImage, or "accepted".
std::string imageError(const BagWriter::Bytes& message) {
  try {
    decodeImage(bytes(message), "bag x.bag /image");
  } catch (const Error& e) {
    return e.what();
  }
  return "accepted";
}

TEST(RosMessages, PaddedImageEqualsTheUnpaddedOne) {
  const BagWriter::Bytes dense = {1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15, 16, 17, 18};
  const RosImage a = decodeImage(bytes(BagWriter::image(7, "bgr8", 3, 2, 9, dense)), "a");
  // Rows padded to 12 bytes and 16 more bytes at the end (a driver's aligned buffer).
  const BagWriter::Bytes padded =
      dense.substr(0, 9) + "PPP" + dense.substr(9, 9) + "PPP" + std::string(16, 'T');
  const RosImage b = decodeImage(bytes(BagWriter::image(7, "bgr8", 3, 2, 12, padded)), "b");
  ASSERT_EQ(b.image.type(), CV_8UC3);
  EXPECT_EQ(cv::norm(a.image, b.image, cv::NORM_INF), 0.0);
  EXPECT_EQ(b.image.at<cv::Vec3b>(0, 0), cv::Vec3b(3, 2, 1));  // bgr8 -> RGB
  EXPECT_EQ(b.header.stamp_ns, 7);
}

TEST(RosMessages, ShortDataAndShortStepAreNamed) {
  EXPECT_EQ(imageError(BagWriter::image(0, "rgb8", 4, 4, 12, std::string(10, 'x'))),
            "bag x.bag /image: image 'rgb8' 4x4: data has 10 bytes < step*height 48 (step 12)");
  EXPECT_EQ(imageError(BagWriter::image(0, "rgb8", 4, 4, 10, std::string(40, 'x'))),
            "bag x.bag /image: image 'rgb8' 4x4: step 10 < width*bytes_per_pixel 12");
  // step 0 was cv::Mat's AUTO_STEP before: now a plain step < row error.
  EXPECT_NE(imageError(BagWriter::image(0, "mono8", 4, 1, 0, "abcd")).find("step 0 < width"),
            std::string::npos);
}

TEST(RosMessages, SizesThatWrapInUint32AreRefused) {
  EXPECT_NE(imageError(BagWriter::image(0, "rgba8", 1u << 30, 1, 0, ""))
                .find("image 'rgba8' 1073741824x1: aspect ratio"),
            std::string::npos);
  EXPECT_NE(imageError(BagWriter::image(0, "mono8", 4, 2, 1u << 31, std::string(16, 'x')))
                .find("data has 16 bytes < step*height 4294967296"),
            std::string::npos);
  // The data length field claims more bytes than the message holds.
  BagWriter::Bytes lying = BagWriter::image(0, "mono8", 2, 2, 2, "abcd");
  lying.replace(lying.size() - 8, 4, BagWriter::u32(0xffffffffu));
  EXPECT_NE(imageError(lying).find("message truncated"), std::string::npos) << imageError(lying);
}

TEST(RosMessages, ZeroElongatedAndUnknownImagesAreRefused) {
  EXPECT_EQ(imageError(BagWriter::image(0, "rgb8", 0, 0, 0, "")),
            "bag x.bag /image: image 'rgb8' 0x0: width and height must be > 0");
  EXPECT_EQ(imageError(BagWriter::image(0, "mono8", 2, 20000, 2, "")),
            "bag x.bag /image: image 'mono8' 2x20000: aspect ratio 10000:1 is above the 8:1 limit");
  EXPECT_NE(imageError(BagWriter::image(0, "yuv422", 2, 2, 4, std::string(8, 'x')))
                .find("image encoding 'yuv422' is not supported; valid: rgb8"),
            std::string::npos);
}

TEST(RosMessages, BigEndianSixteenBitGivesTheSamePixels) {
  const std::uint16_t values[4] = {1500, 0, 65535, 258};
  BagWriter::Bytes le, be;
  for (std::uint16_t v : values) {
    le += {static_cast<char>(v & 0xff), static_cast<char>(v >> 8)};
    be += {static_cast<char>(v >> 8), static_cast<char>(v & 0xff)};
  }
  for (const char* encoding : {"16UC1", "mono16"}) {
    const RosImage a = decodeImage(bytes(BagWriter::image(0, encoding, 2, 2, 4, le)), "le");
    const RosImage b = decodeImage(bytes(BagWriter::image(0, encoding, 2, 2, 4, be, true)), "be");
    ASSERT_EQ(b.image.type(), CV_16UC1) << encoding;
    EXPECT_EQ(cv::norm(a.image, b.image, cv::NORM_INF), 0.0) << encoding;
    EXPECT_EQ(b.image.at<std::uint16_t>(0, 0), 1500) << encoding;
    EXPECT_EQ(b.image.at<std::uint16_t>(1, 1), 258) << encoding;
  }
}

TEST(RosMessages, ColourWithAlphaBecomesRgb) {
  const RosImage rgba =
      decodeImage(bytes(BagWriter::image(0, "rgba8", 1, 1, 4, "\x01\x02\x03\xff")), "");
  ASSERT_EQ(rgba.image.type(), CV_8UC3);
  EXPECT_EQ(rgba.image.at<cv::Vec3b>(0, 0), cv::Vec3b(1, 2, 3));
  const RosImage bgra =
      decodeImage(bytes(BagWriter::image(0, "bgra8", 1, 1, 4, "\x01\x02\x03\xff")), "");
  EXPECT_EQ(bgra.image.at<cv::Vec3b>(0, 0), cv::Vec3b(3, 2, 1));
}

TEST(RosMessages, CameraInfoIntrinsicsAreChecked) {
  const double K[9] = {525, 0, 319.5, 0, 526, 239.5, 0, 0, 1};
  const auto good = bytes(BagWriter::cameraInfo(5, 640, 480, K));
  const RosCameraInfo info = decodeCameraInfo(good.data(), good.size(), "bag /info");
  EXPECT_EQ(info.intrinsics_problem, "");
  EXPECT_EQ(info.K[0], 525.0);
  EXPECT_EQ(info.K[5], 239.5);
  EXPECT_EQ(info.width, 640);
  EXPECT_EQ(info.header.stamp_ns, 5);

  const double nan = std::numeric_limits<double>::quiet_NaN();
  const double bad_cases[][9] = {{0, 0, 319.5, 0, 526, 239.5, 0, 0, 1},
                                 {-525, 0, 319.5, 0, 526, 239.5, 0, 0, 1},
                                 {525, 0, nan, 0, 526, 239.5, 0, 0, 1}};
  const char* expected[] = {"bag /info: camera_info: K[0] (fx) must be > 0, got 0",
                            "bag /info: camera_info: K[0] (fx) must be > 0, got -525",
                            "bag /info: camera_info: K[2] must be finite, got nan"};
  for (int i = 0; i < 3; ++i) {
    const auto b = bytes(BagWriter::cameraInfo(5, 640, 480, bad_cases[i]));
    const RosCameraInfo bad = decodeCameraInfo(b.data(), b.size(), "bag /info");
    EXPECT_EQ(bad.intrinsics_problem.find(expected[i]), 0u) << bad.intrinsics_problem;
    for (double k : bad.K) EXPECT_EQ(k, 0.0) << i;  // uncalibrated: K = 0
  }
  const auto zero_size = bytes(BagWriter::cameraInfo(5, 0, 480, K));
  EXPECT_NE(decodeCameraInfo(zero_size.data(), zero_size.size(), "x")
                .intrinsics_problem.find("width and height must be > 0"),
            std::string::npos);
}

TEST(RosMessages, CameraInfoWithAHugeDistortionCountIsTruncatedNotAllocated) {
  const double K[9] = {525, 0, 319.5, 0, 526, 239.5, 0, 0, 1};
  BagWriter::Bytes message = BagWriter::cameraInfo(5, 640, 480, K, 0);
  // The D length field sits right after the distortion model string.
  const std::size_t d_pos = message.find("plumb_bob") + 9;
  message.replace(d_pos, 4, BagWriter::u32(0xffffffffu));
  const auto b = bytes(message);
  try {
    decodeCameraInfo(b.data(), b.size(), "bag /info");
    FAIL() << "a D of 2^32-1 doubles was accepted";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("bag /info: message truncated"), std::string::npos)
        << e.what();
  }
}

}  // namespace
}  // namespace carve::dataset::internal
