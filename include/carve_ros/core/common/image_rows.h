#pragma once

#include <cstddef>
#include <cstdint>

#include <opencv2/core.hpp>

#include "carve_ros/core/common/image_layout.h"

namespace carve {

// The pixels of a checked raw image (checkImageLayout) as a cv::Mat of CV_8UC1/3/4, CV_16UC1 or
// CV_32FC1, in the message's channel order and this host's byte order. Only width *
// bytes_per_pixel bytes of each row are read, so row padding and a buffer longer than
// step * height are both fine. cv_bridge is not needed (it throws unless data.size() == step *
// height exactly, and trusts sizes that wrap in uint32). Both throw carve::Error when `size` is
// smaller than the layout needs (a layout checked against other data).

// Without a copy where it can: a read-only header over `data` with the layout's step (valid
// only while `data` is; never write through it) when no byte swap is needed and the data and
// step are aligned to the channel size, else a compact host-order copy. Convert or clone() it
// before `data` goes away.
cv::Mat imageRowsView(const ImageLayout& layout, const std::uint8_t* data, std::size_t size);

// Always a compact copy that owns its pixels.
cv::Mat copyImageRows(const ImageLayout& layout, const std::uint8_t* data, std::size_t size);

}  // namespace carve
