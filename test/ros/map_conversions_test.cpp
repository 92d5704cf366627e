#include "carve_ros/ros/map_conversions.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <limits>
#include <string>
#include <vector>

#include <sensor_msgs/PointField.h>

#include "carve_ros/core/common/error.h"
#include "carve_ros/ros/conversions.h"

namespace carve_ros {
namespace {

// The carve::Error message of fromOrganisedCloud, or "accepted". Anything else thrown (or a
// crash) fails the test.
std::string errorOf(const sensor_msgs::PointCloud2& cloud, int stride = 1) {
  try {
    fromOrganisedCloud(cloud, stride);
  } catch (const carve::Error& e) {
    return e.what();
  }
  return "accepted";
}

// A 3x2 organised cloud from toOrganisedCloud: depth 2 m except one invalid pixel.
sensor_msgs::PointCloud2 organised() {
  cv::Mat depth(2, 3, CV_32FC1, cv::Scalar(2.0f));
  depth.at<float>(1, 2) = std::numeric_limits<float>::quiet_NaN();
  cv::Mat rgb(2, 3, CV_8UC3, cv::Scalar(10, 20, 30));
  cv::Mat conf(2, 3, CV_32FC1, cv::Scalar(0.75f));
  const carve::geometry::PinholeCamera camera{2.0, 4.0, 1.0, 0.5, 3, 2};
  return *toOrganisedCloud(depth, rgb, conf, camera, std_msgs::Header());
}

sensor_msgs::PointField* field(sensor_msgs::PointCloud2& cloud, const std::string& name) {
  for (auto& f : cloud.fields) {
    if (f.name == name) return &f;
  }
  return nullptr;
}

TEST(MapConversionsTest, OrganisedCloudRoundTrips) {
  const auto cloud = fromOrganisedCloud(organised(), 1);
  ASSERT_EQ(cloud.size(), 5u);  // the NaN pixel is skipped
  ASSERT_TRUE(cloud.hasColors());
  ASSERT_TRUE(cloud.hasConfidence());
  // Pixel (u=0, v=0): x = (0-1)/2*2 = -1, y = (0-0.5)/4*2 = -0.25, z = 2.
  EXPECT_FLOAT_EQ(cloud.points[0].x(), -1.0f);
  EXPECT_FLOAT_EQ(cloud.points[0].y(), -0.25f);
  EXPECT_FLOAT_EQ(cloud.points[0].z(), 2.0f);
  EXPECT_EQ(cloud.colors[0], (carve::Rgb{10, 20, 30}));
  EXPECT_FLOAT_EQ(cloud.confidence[4], 0.75f);
  EXPECT_EQ(cloud.validate(), "");
  // Stride 2: columns 0 and 2 of row 0 (row 1 is skipped).
  EXPECT_EQ(fromOrganisedCloud(organised(), 2).size(), 2u);
}

TEST(MapConversionsTest, BigEndianCloudGivesTheSamePoints) {
  const sensor_msgs::PointCloud2 little = organised();
  sensor_msgs::PointCloud2 big = little;
  big.is_bigendian = 1;
  for (std::size_t i = 0; i + 3 < big.data.size(); i += 4) {
    std::reverse(big.data.begin() + i, big.data.begin() + i + 4);  // every field is 4 bytes
  }
  const auto a = fromOrganisedCloud(little, 1);
  const auto b = fromOrganisedCloud(big, 1);
  ASSERT_EQ(a.size(), b.size());
  for (std::size_t i = 0; i < a.size(); ++i) {
    EXPECT_EQ(a.points[i], b.points[i]) << i;
    EXPECT_EQ(a.colors[i], b.colors[i]) << i;
    EXPECT_EQ(a.confidence[i], b.confidence[i]) << i;
  }
}

// fromOrganisedCloud written the plain way (pointOffset and memcpy per point, push_back).
carve::PointCloud referenceDecode(const sensor_msgs::PointCloud2& cloud, int stride) {
  const carve::PointCloudLayout layout = checkCloudMessage(cloud);
  carve::PointCloud out;
  auto read = [&](std::size_t offset) {
    float f;
    std::memcpy(&f, &cloud.data[offset], 4);
    return f;
  };
  const std::size_t row_stride = layout.height > 1 ? stride : 1;
  for (std::size_t v = 0; v < layout.height; v += row_stride) {
    for (std::size_t u = 0; u < layout.width; u += stride) {
      const std::size_t p = layout.pointOffset(u, v);
      const Eigen::Vector3f xyz(read(p + layout.x), read(p + layout.y), read(p + layout.z));
      if (!xyz.allFinite()) continue;
      out.points.push_back(xyz);
      std::uint32_t packed;
      std::memcpy(&packed, &cloud.data[p + *layout.rgb], 4);
      out.colors.push_back({static_cast<std::uint8_t>(packed >> 16),
                            static_cast<std::uint8_t>(packed >> 8),
                            static_cast<std::uint8_t>(packed)});
      out.confidence.push_back(read(p + *layout.confidence));
    }
  }
  return out;
}

TEST(MapConversionsTest, DecodeEqualsAReferenceDecodeForEveryStrideAndByteOrder) {
  cv::Mat depth(97, 131, CV_32FC1);
  cv::randu(depth, cv::Scalar(-0.5), cv::Scalar(6.0));  // about 8% invalid
  cv::Mat rgb(97, 131, CV_8UC3);
  cv::randu(rgb, cv::Scalar::all(0), cv::Scalar::all(256));
  cv::Mat conf(97, 131, CV_32FC1);
  cv::randu(conf, cv::Scalar(0.0), cv::Scalar(10.0));
  const carve::geometry::PinholeCamera camera{110.0, 112.0, 65.2, 48.7, 131, 97};
  const sensor_msgs::PointCloud2 little = *toOrganisedCloud(depth, rgb, conf, camera, {});
  sensor_msgs::PointCloud2 big = little;
  big.is_bigendian = 1;
  for (std::size_t i = 0; i + 3 < big.data.size(); i += 4) {
    std::reverse(big.data.begin() + i, big.data.begin() + i + 4);  // every field is 4 bytes
  }
  for (int stride : {1, 2, 3, 130, 131, 1000}) {
    SCOPED_TRACE("stride " + std::to_string(stride));
    const auto expected = referenceDecode(little, stride);
    ASSERT_GT(expected.size(), 0u);
    for (const sensor_msgs::PointCloud2* cloud :
         {&little, static_cast<const sensor_msgs::PointCloud2*>(&big)}) {
      const auto decoded = fromOrganisedCloud(*cloud, stride);
      EXPECT_EQ(decoded.points, expected.points);
      EXPECT_EQ(decoded.colors, expected.colors);
      EXPECT_EQ(decoded.confidence, expected.confidence);
    }
  }
}

// The review's trigger (B2): width 100000, row_step 0, no data read out of bounds (SIGSEGV).
TEST(MapConversionsTest, RowStepThatLiesIsAnError) {
  sensor_msgs::PointCloud2 cloud = organised();
  cloud.width = 100000;
  cloud.height = 1;
  cloud.point_step = 32;
  cloud.row_step = 0;
  cloud.data.clear();
  EXPECT_EQ(errorOf(cloud),
            "PointCloud2 100000x1: point_step 32 * width 100000 = 3200000 > row_step 0");
}

TEST(MapConversionsTest, FieldBeyondThePointIsAnError) {
  sensor_msgs::PointCloud2 cloud = organised();
  field(cloud, "z")->offset = 40;
  EXPECT_EQ(errorOf(cloud),
            "PointCloud2 3x2: field 'z' offset 40 + 4*1 bytes = 44 > point_step 20");
  cloud = organised();
  field(cloud, "rgb")->offset = 30;
  EXPECT_NE(errorOf(cloud).find("field 'rgb' offset 30"), std::string::npos);
}

TEST(MapConversionsTest, XyzMustBeFloat32AndPresent) {
  sensor_msgs::PointCloud2 cloud = organised();
  field(cloud, "x")->datatype = sensor_msgs::PointField::FLOAT64;
  EXPECT_EQ(errorOf(cloud), "PointCloud2 3x2: field 'x' must be FLOAT32, got FLOAT64");
  cloud = organised();
  cloud.fields.erase(std::remove_if(cloud.fields.begin(), cloud.fields.end(),
                                    [](const auto& f) { return f.name == "z"; }),
                     cloud.fields.end());
  EXPECT_EQ(errorOf(cloud), "PointCloud2 3x2: field 'z' is missing (x, y, z are needed)");
}

TEST(MapConversionsTest, SizesThatWrapInUint32AreErrors) {
  // row_step * height = 2^31 * 2 = 2^32: 0 in uint32, so the old check passed on empty data.
  sensor_msgs::PointCloud2 cloud = organised();
  cloud.width = 1;
  cloud.height = 2;
  cloud.row_step = 1u << 31;
  EXPECT_NE(errorOf(cloud).find("bytes < row_step*height 4294967296"), std::string::npos)
      << errorOf(cloud);
  // point_step * width = 2^32 (a driver's 32-byte points).
  cloud = organised();
  cloud.point_step = 32;
  cloud.width = 1u << 27;
  cloud.height = 1;
  cloud.row_step = 32u << 27;  // wraps to 0 itself
  EXPECT_NE(errorOf(cloud).find("= 4294967296 > row_step 0"), std::string::npos);
  // Short data.
  cloud = organised();
  cloud.data.resize(cloud.data.size() - 1);
  EXPECT_NE(errorOf(cloud).find("data has 119 bytes < row_step*height 120"), std::string::npos);
}

TEST(MapConversionsTest, StrideMustBePositive) {
  EXPECT_EQ(errorOf(organised(), 0), "fromOrganisedCloud: stride must be >= 1, got 0");
  EXPECT_EQ(errorOf(organised(), -3), "fromOrganisedCloud: stride must be >= 1, got -3");
}

TEST(MapConversionsTest, PaddedRowsAndUnorganisedCloudsAreRead) {
  // Rows padded to 100 bytes (3 points of 32 + 4), and an unorganised (height 1) view of one row.
  const sensor_msgs::PointCloud2 dense = organised();
  sensor_msgs::PointCloud2 padded = dense;
  padded.row_step = 100;
  padded.data.assign(200, 0xff);
  for (int v = 0; v < 2; ++v) {
    std::memcpy(&padded.data[v * 100], &dense.data[v * dense.row_step], dense.row_step);
  }
  const auto a = fromOrganisedCloud(dense, 1);
  const auto b = fromOrganisedCloud(padded, 1);
  ASSERT_EQ(a.size(), b.size());
  for (std::size_t i = 0; i < a.size(); ++i) EXPECT_EQ(a.points[i], b.points[i]);
  sensor_msgs::PointCloud2 row = dense;
  row.height = 1;
  EXPECT_EQ(fromOrganisedCloud(row, 1).size(), 3u);
  sensor_msgs::PointCloud2 empty = dense;
  empty.width = 0;
  empty.height = 0;
  empty.data.clear();
  EXPECT_TRUE(fromOrganisedCloud(empty, 1).empty());
  // Width 0 makes row_step 0 and no data valid for any height: no 2^32 empty rows are walked.
  empty.height = 0xffffffffu;
  empty.row_step = 0;
  EXPECT_TRUE(fromOrganisedCloud(empty, 1).empty());
}

}  // namespace
}  // namespace carve_ros
