#include "carve_ros/core/common/image_rows.h"

#include <algorithm>
#include <cstring>
#include <string>

#include "carve_ros/core/common/error.h"

namespace carve {
namespace {

int matType(const ImageLayout& layout) {
  if (layout.is_float) return CV_MAKETYPE(CV_32F, layout.channels);
  return CV_MAKETYPE(layout.bytes_per_channel == 2 ? CV_16U : CV_8U, layout.channels);
}

void swapRow(std::uint8_t* row, std::size_t bytes, int width) {
  if (width == 2) {
    for (std::size_t i = 0; i + 1 < bytes; i += 2) std::swap(row[i], row[i + 1]);
  } else if (width == 4) {
    for (std::size_t i = 0; i + 3 < bytes; i += 4) {
      std::swap(row[i], row[i + 3]);
      std::swap(row[i + 1], row[i + 2]);
    }
  }
}

// The layout is normally checkImageLayout's; re-check what reading the rows relies on, without
// trusting any product, so that a hand-made or stale layout cannot read out of bounds.
void checkFits(const ImageLayout& layout, const std::uint8_t* data, std::size_t size) {
  const int bytes = layout.bytes_per_channel;
  const bool valid_shape = layout.width > 0 && layout.height > 0 && layout.channels >= 1 &&
                           layout.channels <= 4 && (bytes == 1 || bytes == 2 || bytes == 4) &&
                           layout.is_float == (bytes == 4);
  const std::size_t row_bytes =
      valid_shape ? static_cast<std::size_t>(layout.width) * layout.channels * bytes : 0;
  if (!valid_shape || data == nullptr || row_bytes != layout.row_bytes || layout.step < row_bytes ||
      layout.step > size / static_cast<std::size_t>(layout.height)) {
    throw Error("image '" + layout.encoding + "' " + std::to_string(layout.width) + "x" +
                std::to_string(layout.height) + ": layout (" + std::to_string(layout.channels) +
                " channels of " + std::to_string(bytes) + " bytes, step " +
                std::to_string(layout.step) + ") does not fit " + std::to_string(size) +
                " bytes of data");
  }
}

cv::Mat copyRows(const ImageLayout& layout, const std::uint8_t* data) {
  cv::Mat out(layout.height, layout.width, matType(layout));
  for (int v = 0; v < layout.height; ++v) {
    std::uint8_t* row = out.ptr<std::uint8_t>(v);
    std::memcpy(row, data + static_cast<std::size_t>(v) * layout.step, layout.row_bytes);
    if (layout.swap_bytes) swapRow(row, layout.row_bytes, layout.bytes_per_channel);
  }
  return out;
}

}  // namespace

cv::Mat imageRowsView(const ImageLayout& layout, const std::uint8_t* data, std::size_t size) {
  checkFits(layout, data, size);
  // In place only when every element is aligned (a bag message's pixels may start anywhere).
  const auto bytes = static_cast<std::size_t>(layout.bytes_per_channel);
  if (layout.swap_bytes || layout.step % bytes != 0 ||
      reinterpret_cast<std::uintptr_t>(data) % bytes != 0) {
    return copyRows(layout, data);
  }
  // cv::Mat takes a non-const pointer; the header is documented read-only.
  return cv::Mat(layout.height, layout.width, matType(layout), const_cast<std::uint8_t*>(data),
                 layout.step);
}

cv::Mat copyImageRows(const ImageLayout& layout, const std::uint8_t* data, std::size_t size) {
  checkFits(layout, data, size);
  return copyRows(layout, data);
}

}  // namespace carve
