#pragma once

#include <cstdint>
#include <string>

namespace carve {

// Size limits every image input path applies before it allocates or resizes anything (the ROS
// boundary, the bag reader, preprocessing, the keyframe gate).
//
// At most 64 Mpx (2^26 pixels): an 8K UHD frame is 33 Mpx, so a real camera stays well below,
// while a message claiming 2^30 x 1 pixels is refused before its size is multiplied out.
constexpr std::uint64_t kMaxImagePixels = std::uint64_t{1} << 26;
// At most 8:1 between the longer and the shorter side (a 360-degree panorama is 2:1, side-by-side
// stereo 2:1..4:1). Preprocessing scales the shorter side to the network's width, so without
// this a 2x20000 mono8 image (40 KB) would become a 518 x 5.18 M RGB crop (8 GB).
constexpr std::uint64_t kMaxImageAspectRatio = 8;

// Empty when width x height is a usable image size, else why not, e.g.
// "aspect ratio 10000:1 is above the 8:1 limit". Exact integer arithmetic, no overflow.
std::string imageSizeProblem(std::uint64_t width, std::uint64_t height);

// Throws carve::Error "<what> <width>x<height>: <problem>" unless the size is usable.
void checkImageSize(std::uint64_t width, std::uint64_t height, const std::string& what);

}  // namespace carve
