#include "carve_ros/core/geometry/pinhole_camera.h"

#include <cmath>

namespace carve::geometry {

double PinholeCamera::fovY() const { return 2.0 * std::atan(0.5 * height / fy); }
double PinholeCamera::fovX() const { return 2.0 * std::atan(0.5 * width / fx); }

}  // namespace carve::geometry
