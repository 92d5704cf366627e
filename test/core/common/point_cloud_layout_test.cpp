#include "carve_ros/core/common/point_cloud_layout.h"

#include <gtest/gtest.h>

#include <cstdint>
#include <string>

#include "carve_ros/core/common/error.h"

namespace carve {
namespace {

constexpr auto kF32 = static_cast<std::uint8_t>(PointFieldType::kFloat32);
constexpr auto kU32 = static_cast<std::uint8_t>(PointFieldType::kUint32);
constexpr auto kF64 = static_cast<std::uint8_t>(PointFieldType::kFloat64);
constexpr auto kU8 = static_cast<std::uint8_t>(PointFieldType::kUint8);

// The PCL XYZRGB layout toOrganisedCloud writes: x y z at 0 4 8, rgb at 16, confidence at 20.
PointCloudFields organised(std::uint32_t width, std::uint32_t height) {
  PointCloudFields c;
  c.fields = {{"x", 0, kF32, 1},
              {"y", 4, kF32, 1},
              {"z", 8, kF32, 1},
              {"rgb", 16, kF32, 1},
              {"confidence", 20, kF32, 1}};
  c.width = width;
  c.height = height;
  c.point_step = 32;
  c.row_step = 32 * width;
  c.data_size = std::size_t{32} * width * height;
  return c;
}

std::string errorOf(const PointCloudFields& c) {
  try {
    checkPointCloudLayout(c);
  } catch (const Error& e) {
    return e.what();
  }
  return "accepted";
}

TEST(PointCloudLayout, OrganisedCloudHasItsOffsets) {
  const PointCloudLayout l = checkPointCloudLayout(organised(3, 2));
  EXPECT_EQ(l.width, 3u);
  EXPECT_EQ(l.height, 2u);
  EXPECT_EQ(l.x, 0u);
  EXPECT_EQ(l.y, 4u);
  EXPECT_EQ(l.z, 8u);
  ASSERT_TRUE(l.rgb.has_value());
  EXPECT_EQ(*l.rgb, 16u);
  ASSERT_TRUE(l.confidence.has_value());
  EXPECT_EQ(*l.confidence, 20u);
  EXPECT_FALSE(l.swap_bytes);
  EXPECT_EQ(l.pointOffset(2, 1), 96u + 64u);
}

TEST(PointCloudLayout, RowStepShorterThanThePointsIsNamed) {
  // The review's trigger: width 100000, row_step 0, no data.
  PointCloudFields c = organised(100000, 1);
  c.row_step = 0;
  c.data_size = 0;
  EXPECT_EQ(errorOf(c),
            "PointCloud2 100000x1: point_step 32 * width 100000 = 3200000 > row_step 0");
}

TEST(PointCloudLayout, ShortDataIsNamed) {
  PointCloudFields c = organised(4, 2);
  c.data_size = 255;
  EXPECT_EQ(errorOf(c), "PointCloud2 4x2: data has 255 bytes < row_step*height 256 (row_step 128)");
  c.data_size = 1000;  // longer is fine
  EXPECT_EQ(errorOf(c), "accepted");
}

TEST(PointCloudLayout, ProductsThatWrapInUint32AreCaught) {
  // row_step * height = 2^32 wraps to 0 in uint32.
  PointCloudFields c = organised(1, 2);
  c.row_step = 1u << 31;
  c.data_size = 64;
  EXPECT_NE(errorOf(c).find("< row_step*height 4294967296"), std::string::npos) << errorOf(c);
  // point_step * width = 2^32 wraps to 0 in uint32.
  c = organised(1u << 27, 1);
  c.row_step = 0;
  c.data_size = 0;
  EXPECT_NE(errorOf(c).find("= 4294967296 > row_step 0"), std::string::npos) << errorOf(c);
}

TEST(PointCloudLayout, FieldsMustFitAPoint) {
  PointCloudFields c = organised(2, 2);
  c.fields[2].offset = 30;  // z at 30 + 4 > 32
  EXPECT_EQ(errorOf(c), "PointCloud2 2x2: field 'z' offset 30 + 4*1 bytes = 34 > point_step 32");
  c = organised(2, 2);
  c.fields[0].offset = 0xfffffffe;  // offset + 4 wraps in uint32
  EXPECT_NE(errorOf(c).find("field 'x' offset 4294967294 + 4*1 bytes = 4294967298"),
            std::string::npos);
  c = organised(2, 2);
  c.fields[4].count = 4;  // confidence 20 + 16 > 32
  EXPECT_NE(errorOf(c).find("field 'confidence' offset 20 + 4*4 bytes = 36 > point_step 32"),
            std::string::npos);
  c = organised(2, 2);
  c.point_step = 0;
  c.row_step = 0;
  EXPECT_EQ(errorOf(c), "PointCloud2 2x2: point_step must be > 0, got 0");
}

TEST(PointCloudLayout, XyzMustBePresentFloat32WithACount) {
  PointCloudFields c = organised(2, 2);
  c.fields[0].datatype = kF64;
  EXPECT_EQ(errorOf(c), "PointCloud2 2x2: field 'x' must be FLOAT32, got FLOAT64");
  c = organised(2, 2);
  c.fields.erase(c.fields.begin() + 2);
  EXPECT_EQ(errorOf(c), "PointCloud2 2x2: field 'z' is missing (x, y, z are needed)");
  c = organised(2, 2);
  c.fields[1].count = 0;
  EXPECT_EQ(errorOf(c), "PointCloud2 2x2: field 'y' must have count >= 1, got 0");
  c = organised(2, 2);
  c.fields[1].datatype = 42;
  EXPECT_EQ(errorOf(c), "PointCloud2 2x2: field 'y' must be FLOAT32, got unknown datatype 42");
  c = organised(2, 2);
  c.fields.push_back({"x", 24, kF32, 1});
  EXPECT_EQ(errorOf(c), "PointCloud2 2x2: field 'x' appears more than once");
}

TEST(PointCloudLayout, OptionalFieldsFollowOneRule) {
  PointCloudFields c = organised(2, 2);
  c.fields[3].datatype = kU32;  // packed rgb as UINT32 is fine
  EXPECT_EQ(errorOf(c), "accepted");
  c.fields[3].datatype = kU8;
  EXPECT_EQ(errorOf(c), "PointCloud2 2x2: field 'rgb' must be FLOAT32 or UINT32, got UINT8");
  c = organised(2, 2);
  c.fields[3].name = "rgba";
  EXPECT_EQ(*checkPointCloudLayout(c).rgb, 16u);
  c.fields[3].offset = 29;
  EXPECT_NE(errorOf(c).find("field 'rgba' offset 29"), std::string::npos);
  c = organised(2, 2);
  c.fields.resize(3);  // x, y, z only
  const PointCloudLayout l = checkPointCloudLayout(c);
  EXPECT_FALSE(l.rgb.has_value());
  EXPECT_FALSE(l.confidence.has_value());
  c.fields.push_back({"intensity", 1000, kF64, 9});  // unused fields are not read, not checked
  EXPECT_EQ(errorOf(c), "accepted");
}

TEST(PointCloudLayout, EmptyAndBigEndianClouds) {
  PointCloudFields c = organised(0, 0);
  c.data_size = 0;
  EXPECT_EQ(errorOf(c), "accepted");
  c = organised(2, 2);
  c.is_bigendian = true;
  EXPECT_TRUE(checkPointCloudLayout(c).swap_bytes);
}

}  // namespace
}  // namespace carve
