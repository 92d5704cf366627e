#include "carve_ros/core/common/image_layout.h"

#include "carve_ros/core/common/error.h"
#include "carve_ros/core/common/image_limits.h"

namespace carve {
namespace {

struct Encoding {
  const char* name;
  int channels;
  int bytes_per_channel;
  bool is_float;
  bool colour;
  bool depth;
};

// In the order the error messages list them.
constexpr Encoding kEncodings[] = {
    {"rgb8", 3, 1, false, true, false},  {"bgr8", 3, 1, false, true, false},
    {"rgba8", 4, 1, false, true, false}, {"bgra8", 4, 1, false, true, false},
    {"mono8", 1, 1, false, true, false}, {"mono16", 1, 2, false, true, true},
    {"32FC1", 1, 4, true, false, true},  {"16UC1", 1, 2, false, false, true},
    {"8UC1", 1, 1, false, false, false},
};

bool accepts(const Encoding& e, ImageUse use) {
  switch (use) {
    case ImageUse::kColour:
      return e.colour;
    case ImageUse::kDepth:
      return e.depth;
    case ImageUse::kAny:
      return true;
  }
  return false;
}

constexpr bool kHostIsBigEndian = __BYTE_ORDER__ == __ORDER_BIG_ENDIAN__;

}  // namespace

std::string supportedImageEncodings(ImageUse use) {
  std::string names;
  for (const Encoding& e : kEncodings) {
    if (accepts(e, use)) names += (names.empty() ? "" : ", ") + std::string(e.name);
  }
  return names;
}

ImageLayout checkImageLayout(const RawImageFields& image, ImageUse use) {
  const Encoding* encoding = nullptr;
  for (const Encoding& e : kEncodings) {
    if (image.encoding == e.name && accepts(e, use)) encoding = &e;
  }
  const char* noun = use == ImageUse::kDepth ? "depth image" : "image";
  if (!encoding) {
    throw Error(std::string(noun) + " encoding '" + image.encoding +
                "' is not supported; valid: " + supportedImageEncodings(use));
  }
  const std::string what = std::string(noun) + " '" + image.encoding + "' " +
                           std::to_string(image.width) + "x" + std::to_string(image.height);
  if (const std::string problem = imageSizeProblem(image.width, image.height); !problem.empty()) {
    throw Error(what + ": " + problem);
  }
  // All in 64 bit: width * channels * bytes wraps in uint32 from width = 2^30 (rgba8) on. The
  // size check above already bounds width, but these must not depend on it.
  const std::uint64_t bytes_per_pixel =
      static_cast<std::uint64_t>(encoding->channels) * encoding->bytes_per_channel;
  const std::uint64_t row_bytes = static_cast<std::uint64_t>(image.width) * bytes_per_pixel;
  if (image.step < row_bytes) {
    throw Error(what + ": step " + std::to_string(image.step) + " < width*bytes_per_pixel " +
                std::to_string(row_bytes));
  }
  const std::uint64_t needed = static_cast<std::uint64_t>(image.step) * image.height;
  if (image.data_size < needed) {
    throw Error(what + ": data has " + std::to_string(image.data_size) + " bytes < step*height " +
                std::to_string(needed) + " (step " + std::to_string(image.step) + ")");
  }
  ImageLayout layout;
  layout.encoding = encoding->name;
  layout.width = static_cast<int>(image.width);
  layout.height = static_cast<int>(image.height);
  layout.channels = encoding->channels;
  layout.bytes_per_channel = encoding->bytes_per_channel;
  layout.is_float = encoding->is_float;
  layout.step = image.step;
  layout.row_bytes = static_cast<std::size_t>(row_bytes);
  layout.swap_bytes = encoding->bytes_per_channel > 1 && image.is_bigendian != kHostIsBigEndian;
  return layout;
}

}  // namespace carve
