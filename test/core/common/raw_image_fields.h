#pragma once

#include <cstddef>
#include <cstdint>
#include <string>

#include "carve_ros/core/common/image_layout.h"

namespace carve::test {

// The fields of an image message, for the layout and row tests.
inline RawImageFields rawImageFields(const std::string& encoding, std::uint32_t width,
                                     std::uint32_t height, std::uint32_t step,
                                     std::size_t data_size, bool big_endian = false) {
  RawImageFields f;
  f.encoding = encoding;
  f.width = width;
  f.height = height;
  f.step = step;
  f.data_size = data_size;
  f.is_bigendian = big_endian;
  return f;
}

}  // namespace carve::test
