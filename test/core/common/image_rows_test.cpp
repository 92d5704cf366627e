#include "carve_ros/core/common/image_rows.h"

#include <gtest/gtest.h>

#include <cstdint>
#include <cstring>
#include <vector>

#include "carve_ros/core/common/error.h"
#include "raw_image_fields.h"

namespace carve {
namespace {

ImageLayout layoutOf(const std::string& encoding, std::uint32_t width, std::uint32_t height,
                     std::uint32_t step, std::size_t data_size, bool big_endian = false) {
  return checkImageLayout(
      test::rawImageFields(encoding, width, height, step, data_size, big_endian), ImageUse::kAny);
}

bool equal(const cv::Mat& a, const cv::Mat& b) {
  return a.size() == b.size() && a.type() == b.type() &&
         cv::countNonZero(cv::Mat(a != b).reshape(1)) == 0;
}

TEST(ImageRows, PaddedRowsAndTrailingBytesAreDropped) {
  // 3x2 rgb8, dense.
  const std::vector<std::uint8_t> dense = {1,  2,  3,  4,  5,  6,  7,  8,  9,
                                           10, 11, 12, 13, 14, 15, 16, 17, 18};
  const cv::Mat a =
      copyImageRows(layoutOf("rgb8", 3, 2, 9, dense.size()), dense.data(), dense.size());
  // The same rows with step 12 (3 padding bytes) and 5 more bytes at the end.
  std::vector<std::uint8_t> padded(12 * 2 + 5, 0xee);
  std::memcpy(&padded[0], &dense[0], 9);
  std::memcpy(&padded[12], &dense[9], 9);
  const cv::Mat b =
      copyImageRows(layoutOf("rgb8", 3, 2, 12, padded.size()), padded.data(), padded.size());
  ASSERT_EQ(a.type(), CV_8UC3);
  EXPECT_TRUE(a.isContinuous());
  EXPECT_TRUE(equal(a, b));
  EXPECT_EQ(b.at<cv::Vec3b>(1, 2), cv::Vec3b(16, 17, 18));
}

TEST(ImageRows, BigEndianSixteenBitEqualsLittleEndian) {
  const std::uint16_t values[4] = {1500, 0, 65535, 258};
  std::vector<std::uint8_t> le(8), be(8);
  for (int i = 0; i < 4; ++i) {
    le[2 * i] = values[i] & 0xff;
    le[2 * i + 1] = values[i] >> 8;
    be[2 * i] = values[i] >> 8;
    be[2 * i + 1] = values[i] & 0xff;
  }
  for (const char* encoding : {"16UC1", "mono16"}) {
    const cv::Mat a = copyImageRows(layoutOf(encoding, 2, 2, 4, 8, false), le.data(), le.size());
    const cv::Mat b = copyImageRows(layoutOf(encoding, 2, 2, 4, 8, true), be.data(), be.size());
    ASSERT_EQ(a.type(), CV_16UC1);
    EXPECT_TRUE(equal(a, b)) << encoding;
    EXPECT_EQ(b.at<std::uint16_t>(0, 0), 1500);
    EXPECT_EQ(b.at<std::uint16_t>(1, 1), 258);
  }
}

TEST(ImageRows, BigEndianFloatEqualsLittleEndian) {
  const float value = 1.25f;
  std::uint8_t le[4], be[4];
  std::memcpy(le, &value, 4);
  for (int i = 0; i < 4; ++i) be[i] = le[3 - i];
  const cv::Mat b = copyImageRows(layoutOf("32FC1", 1, 1, 4, 4, true), be, 4);
  ASSERT_EQ(b.type(), CV_32FC1);
  EXPECT_EQ(b.at<float>(0, 0), 1.25f);
}

TEST(ImageRows, OddStepOfSixteenBitRowsIsCopied) {
  // step 5 for a 2-pixel mono16 row: a cv::Mat view could not use it, the copy can.
  const std::vector<std::uint8_t> data = {1, 0, 2, 0, 0xff, 3, 0, 4, 0, 0xff};
  const cv::Mat m =
      copyImageRows(layoutOf("mono16", 2, 2, 5, data.size()), data.data(), data.size());
  EXPECT_EQ(m.at<std::uint16_t>(0, 1), 2);
  EXPECT_EQ(m.at<std::uint16_t>(1, 0), 3);
}

TEST(ImageRows, ViewReadsInPlaceWhenItCanAndCopiesOtherwise) {
  std::vector<std::uint8_t> data(12 * 2 + 5, 0xee);  // 3x2 rgb8, step 12, trailing bytes
  for (int i = 0; i < 9; ++i) data[i] = data[12 + i] = static_cast<std::uint8_t>(i);
  const ImageLayout l = layoutOf("rgb8", 3, 2, 12, data.size());
  const cv::Mat view = imageRowsView(l, data.data(), data.size());
  EXPECT_EQ(view.data, data.data());  // no copy
  EXPECT_EQ(view.step[0], 12u);
  EXPECT_TRUE(equal(view, copyImageRows(l, data.data(), data.size())));
  // Big-endian 16 bit, an odd step and a misaligned start all need a copy.
  std::vector<std::uint8_t> words = {0, 1, 0, 2, 0, 3, 0, 4, 0xff};
  const cv::Mat swapped = imageRowsView(layoutOf("16UC1", 2, 2, 4, 8, true), words.data(), 8);
  EXPECT_NE(swapped.data, words.data());
  EXPECT_EQ(swapped.at<std::uint16_t>(1, 1), 4);
  const cv::Mat misaligned =
      imageRowsView(layoutOf("16UC1", 2, 2, 4, 8), words.data() + 1, 8);  // starts at an odd byte
  EXPECT_NE(misaligned.data, words.data() + 1);
  EXPECT_EQ(misaligned.at<std::uint16_t>(0, 0), 1);  // bytes 1, 0 little-endian
  const cv::Mat odd_step = imageRowsView(layoutOf("mono16", 1, 2, 3, 6), words.data(), 6);
  EXPECT_NE(odd_step.data, words.data());
  EXPECT_THROW(imageRowsView(l, data.data(), 23), Error);
}

TEST(ImageRows, ALayoutThatDoesNotFitTheDataIsRefused) {
  const std::vector<std::uint8_t> data(12);
  ImageLayout l = layoutOf("rgb8", 2, 2, 6, 12);
  EXPECT_THROW(copyImageRows(l, data.data(), 11), Error);
  EXPECT_THROW(copyImageRows(l, nullptr, 12), Error);
  l.step = 1;  // less than a row
  EXPECT_THROW(copyImageRows(l, data.data(), 12), Error);
  l = layoutOf("rgb8", 2, 2, 6, 12);
  l.width = 1 << 30;  // row_bytes no longer matches
  EXPECT_THROW(copyImageRows(l, data.data(), 12), Error);
  l = layoutOf("rgb8", 2, 2, 6, 12);
  l.step = std::size_t{1} << 62;  // step * height would overflow
  EXPECT_THROW(copyImageRows(l, data.data(), 12), Error);
}

}  // namespace
}  // namespace carve
