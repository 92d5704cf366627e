#include "carve_ros/ros/compressed_conversions.h"

#include <string>

#include "carve_ros/core/common/compressed_image.h"
#include "carve_ros/core/common/error.h"

namespace carve_ros {
namespace {

template <typename Decode>
cv::Mat decodeNamed(const sensor_msgs::CompressedImage& image, Decode&& decode) {
  try {
    return decode(image.data.data(), image.data.size(), image.format);
  } catch (const carve::Error& e) {
    throw carve::Error("CompressedImage (frame '" + image.header.frame_id + "', format '" +
                       image.format + "'): " + e.what());
  }
}

}  // namespace

cv::Mat toRgb(const sensor_msgs::CompressedImage& image) {
  return decodeNamed(image, carve::decodeCompressedColour);
}

cv::Mat toDepthMetres(const sensor_msgs::CompressedImage& image) {
  return decodeNamed(image, carve::decodeCompressedDepth);
}

}  // namespace carve_ros
