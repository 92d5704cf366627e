// Inputs the libFuzzer harnesses test/fuzz/ros_{image,cloud,camera_info}_fuzz.cpp found
// (scripts/fuzz), replayed in the normal suite: every file under test/fuzz/regressions/<target>/
// is a serialized message (ros_cloud: one stride byte first) that once crashed a conversion.
// The contract: the conversion returns or throws carve::Error; nothing else escapes.

#include <filesystem>
#include <fstream>
#include <iterator>
#include <string>
#include <typeinfo>
#include <vector>

#include <gtest/gtest.h>
#include <ros/serialization.h>

#include "../fuzz/ros_wire.h"
#include "carve_ros/core/common/error.h"
#include "carve_ros/ros/conversions.h"
#include "carve_ros/ros/map_conversions.h"

namespace carve_ros {
namespace {

using Bytes = std::vector<std::uint8_t>;

std::vector<std::filesystem::path> savedInputs(const std::string& target) {
  const auto dir = std::filesystem::path(CARVE_SOURCE_DIR) / "test/fuzz/regressions" / target;
  std::vector<std::filesystem::path> files;
  if (std::filesystem::is_directory(dir)) {
    for (const auto& entry : std::filesystem::directory_iterator(dir))
      files.push_back(entry.path());
  }
  return files;
}

Bytes readBytes(const std::filesystem::path& file) {
  std::ifstream in(file, std::ios::binary);
  return Bytes(std::istreambuf_iterator<char>(in), {});
}

template <typename Message>
Message deserialize(Bytes bytes) {
  Message message;
  ros::serialization::IStream stream(bytes.data(), static_cast<std::uint32_t>(bytes.size()));
  ros::serialization::deserialize(stream, message);
  return message;
}

// "" when `body` returned or threw carve::Error, else what escaped.
template <typename Body>
std::string escaped(Body&& body) {
  try {
    body();
  } catch (const carve::Error&) {
  } catch (const std::exception& e) {
    return std::string(typeid(e).name()) + ": " + e.what();
  }
  return "";
}

// Found at commit 0fb5d31 in under 100 executions: mono16 47 x 1701667171, step 8, no data.
// toDepthMetres handed it to cv_bridge unchecked, whose cv_bridge::Exception would have ended
// the nodelet manager (review B1).
TEST(FuzzRegression, ImagesThatCrashedAConversion) {
  const auto files = savedInputs("ros_image");
  ASSERT_FALSE(files.empty());
  for (const auto& file : files) {
    const Bytes bytes = readBytes(file);
    ASSERT_TRUE(carve::fuzz::imageIsFramed(bytes.data(), bytes.size())) << file;
    const auto image = deserialize<sensor_msgs::Image>(bytes);
    EXPECT_EQ(escaped([&] { toRgb(image); }), "") << file;
    EXPECT_EQ(escaped([&] { toDepthMetres(image); }), "") << file;
    EXPECT_THROW(toDepthMetres(image), carve::Error) << file;  // each of these is malformed
  }
}

// Found at commit 0fb5d31 in under 200 executions: a 4x3 x/y/z cloud with point_step 0,
// row_step 0 and no data passed the only check (data.size() >= row_step * height), and
// fromOrganisedCloud indexed the empty data (review B2).
TEST(FuzzRegression, CloudsThatCrashedAConversion) {
  const auto files = savedInputs("ros_cloud");
  ASSERT_FALSE(files.empty());
  for (const auto& file : files) {
    const Bytes bytes = readBytes(file);
    ASSERT_GE(bytes.size(), 1u) << file;
    const int stride = 1 + bytes[0] % 8;
    const Bytes message(bytes.begin() + 1, bytes.end());
    ASSERT_TRUE(carve::fuzz::pointCloud2IsFramed(message.data(), message.size())) << file;
    const auto cloud = deserialize<sensor_msgs::PointCloud2>(message);
    EXPECT_EQ(escaped([&] { fromOrganisedCloud(cloud, stride); }), "") << file;
    EXPECT_THROW(fromOrganisedCloud(cloud, stride), carve::Error) << file;
  }
}

}  // namespace
}  // namespace carve_ros
