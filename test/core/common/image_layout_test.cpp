#include "carve_ros/core/common/image_layout.h"

#include <gtest/gtest.h>

#include <cstdint>
#include <string>

#include "carve_ros/core/common/error.h"
#include "raw_image_fields.h"

namespace carve {
namespace {

using test::rawImageFields;

// The carve::Error message of checkImageLayout, or "accepted".
std::string errorOf(const RawImageFields& f, ImageUse use = ImageUse::kAny) {
  try {
    checkImageLayout(f, use);
  } catch (const Error& e) {
    return e.what();
  }
  return "accepted";
}

TEST(ImageLayout, DenseImageHasItsLayout) {
  const ImageLayout l =
      checkImageLayout(rawImageFields("rgb8", 640, 480, 1920, 921600), ImageUse::kColour);
  EXPECT_EQ(l.encoding, "rgb8");
  EXPECT_EQ(l.width, 640);
  EXPECT_EQ(l.height, 480);
  EXPECT_EQ(l.channels, 3);
  EXPECT_EQ(l.bytes_per_channel, 1);
  EXPECT_EQ(l.step, 1920u);
  EXPECT_EQ(l.row_bytes, 1920u);
  EXPECT_EQ(l.bytesNeeded(), 921600u);
  EXPECT_FALSE(l.swap_bytes);
  EXPECT_FALSE(l.is_float);
  const ImageLayout d = checkImageLayout(rawImageFields("32FC1", 4, 2, 16, 32), ImageUse::kDepth);
  EXPECT_TRUE(d.is_float);
  EXPECT_EQ(d.bytes_per_channel, 4);
}

TEST(ImageLayout, PaddedRowsAndLongerDataAreAccepted) {
  // A driver with 64-byte aligned rows and a buffer 16 bytes longer than step * height.
  const ImageLayout l =
      checkImageLayout(rawImageFields("bgr8", 10, 3, 64, 64 * 3 + 16), ImageUse::kAny);
  EXPECT_EQ(l.step, 64u);
  EXPECT_EQ(l.row_bytes, 30u);
  EXPECT_EQ(l.bytesNeeded(), 192u);
}

TEST(ImageLayout, StepShorterThanARowIsNamed) {
  EXPECT_EQ(errorOf(rawImageFields("rgb8", 640, 480, 1000, 1000 * 480)),
            "image 'rgb8' 640x480: step 1000 < width*bytes_per_pixel 1920");
  EXPECT_NE(
      errorOf(rawImageFields("mono16", 10, 10, 19, 190)).find("step 19 < width*bytes_per_pixel 20"),
      std::string::npos);
}

TEST(ImageLayout, ShortDataIsNamed) {
  EXPECT_EQ(errorOf(rawImageFields("rgb8", 4, 4, 12, 10)),
            "image 'rgb8' 4x4: data has 10 bytes < step*height 48 (step 12)");
  EXPECT_NE(errorOf(rawImageFields("rgb8", 4, 4, 12, 47)).find("47 bytes < step*height 48"),
            std::string::npos);
}

TEST(ImageLayout, SizesThatWrapInUint32AreRefused) {
  // rgba8 width 2^30: width * 4 wraps to 0 in uint32, so step 0 and no data "fit".
  const std::string wrap = errorOf(rawImageFields("rgba8", 1u << 30, 1, 0, 0));
  EXPECT_NE(wrap.find("image 'rgba8' 1073741824x1: aspect ratio"), std::string::npos) << wrap;
  // step * height wraps to 0 in uint32 (2^31 * 2); in 64 bit it needs 4 GiB.
  const std::string step_wrap = errorOf(rawImageFields("mono8", 4, 2, 1u << 31, 16));
  EXPECT_NE(step_wrap.find("data has 16 bytes < step*height 4294967296"), std::string::npos)
      << step_wrap;
  // A square image whose byte size wraps: refused by the pixel limit first.
  EXPECT_NE(errorOf(rawImageFields("rgba8", 40000, 40000, 160000, 0)).find("pixels (64 Mpx)"),
            std::string::npos);
}

TEST(ImageLayout, ZeroSizesAreRefused) {
  EXPECT_EQ(errorOf(rawImageFields("rgb8", 0, 0, 0, 0)),
            "image 'rgb8' 0x0: width and height must be > 0");
  EXPECT_NE(errorOf(rawImageFields("mono8", 0, 5, 0, 0)).find("must be > 0"), std::string::npos);
  EXPECT_NE(errorOf(rawImageFields("mono8", 5, 0, 5, 0)).find("must be > 0"), std::string::npos);
}

TEST(ImageLayout, ElongatedImagesAreRefusedBeforeAnyResize) {
  EXPECT_EQ(errorOf(rawImageFields("mono8", 2, 20000, 2, 40000)),
            "image 'mono8' 2x20000: aspect ratio 10000:1 is above the 8:1 limit");
}

TEST(ImageLayout, EncodingsDependOnTheUse) {
  EXPECT_EQ(errorOf(rawImageFields("yuv422", 2, 2, 4, 8)),
            "image encoding 'yuv422' is not supported; valid: rgb8, bgr8, rgba8, bgra8, mono8, "
            "mono16, 32FC1, 16UC1, 8UC1");
  EXPECT_EQ(errorOf(rawImageFields("32FC1", 1, 1, 4, 4), ImageUse::kColour),
            "image encoding '32FC1' is not supported; valid: rgb8, bgr8, rgba8, bgra8, mono8, "
            "mono16");
  EXPECT_EQ(errorOf(rawImageFields("rgb8", 1, 1, 3, 3), ImageUse::kDepth),
            "depth image encoding 'rgb8' is not supported; valid: mono16, 32FC1, 16UC1");
  EXPECT_EQ(errorOf(rawImageFields("", 1, 1, 3, 3)).find("image encoding '' is not supported"), 0u);
  EXPECT_EQ(errorOf(rawImageFields("mono16", 1, 1, 2, 2), ImageUse::kDepth), "accepted");
  EXPECT_EQ(errorOf(rawImageFields("8UC1", 1, 1, 1, 1), ImageUse::kAny), "accepted");
}

TEST(ImageLayout, BigEndianMultiByteDataIsMarkedForSwapping) {
  EXPECT_TRUE(
      checkImageLayout(rawImageFields("mono16", 2, 2, 4, 8, true), ImageUse::kAny).swap_bytes);
  EXPECT_TRUE(
      checkImageLayout(rawImageFields("16UC1", 2, 2, 4, 8, true), ImageUse::kAny).swap_bytes);
  EXPECT_TRUE(
      checkImageLayout(rawImageFields("32FC1", 2, 2, 8, 16, true), ImageUse::kAny).swap_bytes);
  EXPECT_FALSE(
      checkImageLayout(rawImageFields("16UC1", 2, 2, 4, 8, false), ImageUse::kAny).swap_bytes);
  // One byte per channel: the flag does not matter.
  EXPECT_FALSE(
      checkImageLayout(rawImageFields("rgb8", 2, 2, 6, 12, true), ImageUse::kAny).swap_bytes);
}

}  // namespace
}  // namespace carve
