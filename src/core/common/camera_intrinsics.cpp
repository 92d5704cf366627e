#include "carve_ros/core/common/camera_intrinsics.h"

#include <cmath>
#include <sstream>

#include "carve_ros/core/common/error.h"
#include "carve_ros/core/common/image_limits.h"

namespace carve {
namespace {

std::string number(double value) {
  std::ostringstream out;
  out << value;
  return out.str();
}

template <typename Values>
std::string firstNonFinite(const char* name, const Values& values) {
  for (std::size_t i = 0; i < values.size(); ++i) {
    if (!std::isfinite(values[i])) {
      return std::string(name) + "[" + std::to_string(i) + "] must be finite, got " +
             number(values[i]);
    }
  }
  return {};
}

}  // namespace

std::string cameraIntrinsicsProblem(const CameraInfoFields& info) {
  if (info.width == 0 || info.height == 0) {
    return "width and height must be > 0, got " + std::to_string(info.width) + "x" +
           std::to_string(info.height);
  }
  if (const std::string size = imageSizeProblem(info.width, info.height); !size.empty()) {
    return std::to_string(info.width) + "x" + std::to_string(info.height) + ": " + size;
  }
  for (const std::string& problem :
       {firstNonFinite("K", info.K), firstNonFinite("P", info.P), firstNonFinite("D", info.D)}) {
    if (!problem.empty()) return problem;
  }
  if (!(info.K[0] > 0.0)) {
    return "K[0] (fx) must be > 0, got " + number(info.K[0]) +
           (info.K[0] == 0.0 ? " (an uncalibrated camera)" : "");
  }
  if (!(info.K[4] > 0.0)) return "K[4] (fy) must be > 0, got " + number(info.K[4]);
  return {};
}

CameraIntrinsics checkCameraIntrinsics(const CameraInfoFields& info) {
  if (const std::string problem = cameraIntrinsicsProblem(info); !problem.empty()) {
    throw Error("camera_info: " + problem);
  }
  return CameraIntrinsics{info.K[0],
                          info.K[4],
                          info.K[2],
                          info.K[5],
                          static_cast<int>(info.width),
                          static_cast<int>(info.height)};
}

}  // namespace carve
