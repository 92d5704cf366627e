#include "carve_ros/core/common/image_limits.h"

#include <algorithm>

#include "carve_ros/core/common/error.h"

namespace carve {

std::string imageSizeProblem(std::uint64_t width, std::uint64_t height) {
  if (width == 0 || height == 0) return "width and height must be > 0";
  const std::uint64_t longer = std::max(width, height);
  const std::uint64_t shorter = std::min(width, height);
  // Aspect first: it bounds the pixel count's factors, so the product below cannot overflow
  // (longer <= 8 * shorter and, if it passes, shorter <= sqrt(2^26)).
  if (longer / shorter > kMaxImageAspectRatio ||
      (longer / shorter == kMaxImageAspectRatio && longer % shorter != 0)) {
    return "aspect ratio " + std::to_string(longer / shorter) + ":1 is above the " +
           std::to_string(kMaxImageAspectRatio) + ":1 limit";
  }
  if (shorter > kMaxImagePixels || shorter * shorter > kMaxImagePixels ||
      width * height > kMaxImagePixels) {
    return "more than " + std::to_string(kMaxImagePixels) + " pixels (64 Mpx), the limit";
  }
  return {};
}

void checkImageSize(std::uint64_t width, std::uint64_t height, const std::string& what) {
  if (const std::string problem = imageSizeProblem(width, height); !problem.empty()) {
    throw Error(what + " " + std::to_string(width) + "x" + std::to_string(height) + ": " + problem);
  }
}

}  // namespace carve
