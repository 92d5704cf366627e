#pragma once

#include <string>
#include <vector>

#include <Eigen/Geometry>

#include "carve_ros/core/sim/sim_options.h"

namespace carve::sim {

// A smooth camera trajectory through the built-in room, traversed at constant horizontal speed
// (arc-length parametrised), with a gentle height bob and yaw / pitch / roll sway on top.
class CameraPath {
 public:
  struct Config {
    PathKind kind = PathKind::kOrbit;
    double speed_mps = 0.5;  // horizontal speed along the curve
    double height_m = 1.4;
    Eigen::Vector2d centre_m = Eigen::Vector2d::Zero();
    Eigen::Vector2d radii_m = Eigen::Vector2d(1.7, 1.3);  // ellipse / figure-eight half sizes
    double bob_m = 0.04;                                  // height oscillation amplitude
    double yaw_sway_rad = 0.3;                            // heading oscillation amplitude
    double pitch_rad = -0.2;                              // mean pitch (negative = looking down)
    double pitch_sway_rad = 0.08;                         // pitch oscillation amplitude
    double roll_sway_rad = 0.03;
    double tilt_rad = 0.0;  // fixed extra pitch down about the camera's x axis
    double roll_rad = 0.0;  // fixed extra roll about the optical axis (right-handed, z forward)
    std::string validate() const;
  };

  explicit CameraPath(const Config& config);

  // Camera optical frame (z forward, x right, y down) to world (z up) at time_s >= 0.
  Eigen::Isometry3d T_W_C(double time_s) const;

  double lapLength_m() const { return arc_length_m_.back(); }
  const Config& config() const { return config_; }

 private:
  Eigen::Vector2d curve(double s) const;    // horizontal position at curve parameter s
  Eigen::Vector2d tangent(double s) const;  // d curve / ds
  double parameterAt(double distance_m) const;

  Config config_;
  std::vector<double> arc_length_m_;  // cumulative length at s = 2 pi i / (n - 1)
};

}  // namespace carve::sim
