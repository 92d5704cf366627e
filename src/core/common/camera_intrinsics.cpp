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

std::string cameraIntrinsicsProblem(const CameraInfoFields& info, CameraMatrix matrix) {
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
  const bool p = matrix == CameraMatrix::kP;
  const double fx = p ? info.P[0] : info.K[0];
  const double fy = p ? info.P[5] : info.K[4];
  if (!(fx > 0.0)) {
    return std::string(p ? "P[0]" : "K[0]") + " (fx) must be > 0, got " + number(fx) +
           (fx == 0.0 ? " (an uncalibrated camera)" : "");
  }
  if (!(fy > 0.0)) return std::string(p ? "P[5]" : "K[4]") + " (fy) must be > 0, got " + number(fy);
  return {};
}

CameraIntrinsics checkCameraIntrinsics(const CameraInfoFields& info, CameraMatrix matrix) {
  if (const std::string problem = cameraIntrinsicsProblem(info, matrix); !problem.empty()) {
    throw Error("camera_info: " + problem);
  }
  const int width = static_cast<int>(info.width), height = static_cast<int>(info.height);
  if (matrix == CameraMatrix::kP)
    return CameraIntrinsics{info.P[0], info.P[5], info.P[2], info.P[6], width, height};
  return CameraIntrinsics{info.K[0], info.K[4], info.K[2], info.K[5], width, height};
}

std::string distortionDescription(const CameraInfoFields& info) {
  bool distorted = false;
  std::string values;
  for (const double d : info.D) {
    distorted = distorted || d != 0.0;
    values += (values.empty() ? "" : ", ") + number(d);
  }
  if (!distorted) return {};
  const std::string model = info.distortion_model.empty() ? "(unnamed)" : info.distortion_model;
  return model + " distortion D = [" + values + "]";
}

bool rectifiableDistortionModel(const std::string& model) {
  return model == "plumb_bob" || model == "rational_polynomial" || model == "equidistant";
}

}  // namespace carve
