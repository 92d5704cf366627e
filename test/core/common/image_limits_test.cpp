#include "carve_ros/core/common/image_limits.h"

#include <gtest/gtest.h>

#include <cstdint>
#include <limits>

#include "carve_ros/core/common/error.h"

namespace carve {
namespace {

TEST(ImageLimits, UsualCameraSizesPass) {
  EXPECT_EQ(imageSizeProblem(640, 480), "");
  EXPECT_EQ(imageSizeProblem(7680, 4320), "");  // 8K UHD, 33 Mpx
  EXPECT_EQ(imageSizeProblem(1, 1), "");
  EXPECT_EQ(imageSizeProblem(8, 1), "");  // exactly 8:1
  EXPECT_EQ(imageSizeProblem(1, 8), "");
}

TEST(ImageLimits, ZeroElongatedAndHugeSizesAreRefused) {
  EXPECT_EQ(imageSizeProblem(0, 480), "width and height must be > 0");
  EXPECT_EQ(imageSizeProblem(640, 0), "width and height must be > 0");
  EXPECT_EQ(imageSizeProblem(2, 20000), "aspect ratio 10000:1 is above the 8:1 limit");
  EXPECT_NE(imageSizeProblem(17, 2).find("aspect ratio 8:1"), std::string::npos);  // 8.5:1
  EXPECT_NE(imageSizeProblem(9000, 9000).find("more than 67108864 pixels"), std::string::npos);
  // Sizes whose product overflows 64 bit are refused without computing it.
  const std::uint64_t big = std::numeric_limits<std::uint32_t>::max();
  EXPECT_NE(imageSizeProblem(big, big).find("pixels"), std::string::npos);
  EXPECT_NE(imageSizeProblem(std::uint64_t{1} << 40, std::uint64_t{1} << 40).find("pixels"),
            std::string::npos);
  EXPECT_NE(imageSizeProblem(std::uint64_t{1} << 30, 1).find("aspect"), std::string::npos);
}

TEST(ImageLimits, CheckThrowsNamingWhatAndSize) {
  EXPECT_NO_THROW(checkImageSize(640, 480, "frame"));
  try {
    checkImageSize(2, 20000, "frame");
    FAIL() << "2x20000 accepted";
  } catch (const Error& e) {
    EXPECT_STREQ(e.what(), "frame 2x20000: aspect ratio 10000:1 is above the 8:1 limit");
  }
}

}  // namespace
}  // namespace carve
