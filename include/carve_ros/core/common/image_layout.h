#pragma once

#include <cstddef>
#include <cstdint>
#include <string>

namespace carve {

// What a raw image (sensor_msgs/Image, from a live topic or a bag) is read for; each use accepts
// its own encodings:
//   kColour: rgb8, bgr8, rgba8, bgra8, mono8, mono16
//   kDepth:  32FC1 (metres), 16UC1 and mono16 (millimetres), REP 118
//   kAny:    all of the above and 8UC1 (the bag reader decides what each topic means)
enum class ImageUse { kColour, kDepth, kAny };

// The encodings `use` accepts, comma-separated ("rgb8, bgr8, ...").
std::string supportedImageEncodings(ImageUse use);

// The fields of a sensor_msgs/Image without ROS types: what a message claims about itself.
// `data_size` is the number of bytes actually present.
struct RawImageFields {
  std::uint32_t width = 0;
  std::uint32_t height = 0;
  std::string encoding;
  bool is_bigendian = false;
  std::uint32_t step = 0;  // bytes from the start of one row to the next
  std::size_t data_size = 0;
};

// A raw image's layout once checked: every size fits its data, computed in 64 bit.
struct ImageLayout {
  std::string encoding;
  int width = 0;
  int height = 0;
  int channels = 0;           // 1, 3 or 4
  int bytes_per_channel = 0;  // 1, 2 or 4
  bool is_float = false;      // 32FC1
  std::size_t step = 0;       // bytes between rows in the data (>= row_bytes)
  std::size_t row_bytes = 0;  // width * channels * bytes_per_channel: what a row holds
  bool swap_bytes = false;    // multi-byte channels in the other byte order than this host

  // Bytes the rows span: step * height. The data may be longer (a padded driver buffer).
  std::size_t bytesNeeded() const { return step * static_cast<std::size_t>(height); }
};

// Checks a raw image field by field before any of its data is touched: a supported encoding for
// `use`, width and height > 0 and within kMaxImagePixels / kMaxImageAspectRatio
// (image_limits.h), step >= width * bytes_per_pixel, and data_size >= step * height (longer
// data is accepted: only the rows are read). Big-endian 16- and 32-bit data is accepted and
// marked for swapping. Throws carve::Error naming the field, what was expected and what came,
// e.g. "image 'rgb8' 640x480: step 1000 < width*bytes_per_pixel 1920".
ImageLayout checkImageLayout(const RawImageFields& image, ImageUse use);

}  // namespace carve
