// libFuzzer harness: a serialized sensor_msgs/Image into the validator (checkImageLayout, for
// the bag reader's kAny use, and copyImageRows) and the conversions the image and depth
// callbacks run (toRgb, toDepthMetres). carve::Error is the only acceptable rejection; a layout
// the validator accepts must fit the data, and a result must have the message's size and type.

#include <algorithm>
#include <cstdint>
#include <string>

#include <ros/serialization.h>
#include <sensor_msgs/Image.h>

#include "carve_ros/core/common/image_layout.h"
#include "carve_ros/core/common/image_limits.h"
#include "carve_ros/core/common/image_rows.h"
#include "carve_ros/ros/conversions.h"
#include "fuzz_support.h"
#include "ros_wire.h"

namespace {
constexpr const char* kTarget = "ros_image";

void checkSize(const cv::Mat& out, const sensor_msgs::Image& image, int type, const char* what) {
  if (out.type() != type || out.cols != static_cast<int>(image.width) ||
      out.rows != static_cast<int>(image.height)) {
    carve::fuzz::violated(kTarget, std::string(what) + " returned " + std::to_string(out.cols) +
                                       "x" + std::to_string(out.rows) + " type " +
                                       std::to_string(out.type()) + " for a " +
                                       std::to_string(image.width) + "x" +
                                       std::to_string(image.height) + " " + image.encoding);
  }
}
}  // namespace

extern "C" int LLVMFuzzerInitialize(int*, char***) {
  carve::fuzz::silenceCoreLog();
  return 0;
}

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  if (!carve::fuzz::imageIsFramed(data, size)) return -1;  // not a receivable message
  sensor_msgs::Image image;
  try {
    ros::serialization::IStream stream(const_cast<std::uint8_t*>(data),
                                       static_cast<std::uint32_t>(size));
    ros::serialization::deserialize(stream, image);
  } catch (const ros::serialization::StreamOverrunException&) {
    return -1;
  }
  carve::fuzz::expectOnlyCarveErrors(kTarget, [&] {
    const carve::ImageLayout layout = carve_ros::checkImageMessage(image, carve::ImageUse::kAny);
    const std::uint64_t w = image.width, h = image.height;
    if (layout.width != static_cast<int>(w) || layout.height != static_cast<int>(h) ||
        layout.row_bytes != w * layout.channels * layout.bytes_per_channel ||
        layout.row_bytes > layout.step || layout.step != image.step ||
        layout.bytesNeeded() > image.data.size() || w * h > carve::kMaxImagePixels ||
        std::max(w, h) > carve::kMaxImageAspectRatio * std::min(w, h)) {
      carve::fuzz::violated(kTarget, "checkImageLayout accepted " + std::to_string(w) + "x" +
                                         std::to_string(h) + " " + image.encoding + " step " +
                                         std::to_string(image.step) + " with " +
                                         std::to_string(image.data.size()) + " bytes");
    }
    const cv::Mat rows = carve::copyImageRows(layout, image.data.data(), image.data.size());
    if (rows.cols != layout.width || rows.rows != layout.height ||
        rows.elemSize() != static_cast<std::size_t>(layout.channels * layout.bytes_per_channel)) {
      carve::fuzz::violated(kTarget, "copyImageRows returned a " + std::to_string(rows.cols) + "x" +
                                         std::to_string(rows.rows) + " image");
    }
  });
  carve::fuzz::expectOnlyCarveErrors(
      kTarget, [&] { checkSize(carve_ros::toRgb(image), image, CV_8UC3, "toRgb"); });
  carve::fuzz::expectOnlyCarveErrors(kTarget, [&] {
    checkSize(carve_ros::toDepthMetres(image), image, CV_32FC1, "toDepthMetres");
  });
  return 0;
}
