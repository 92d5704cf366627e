#pragma once

#include <cstdint>

#include <Eigen/Core>

namespace carve::sim::internal {

// The procedural patterns of the built-in room. Each is a pure function of surface coordinates
// (metres), so a surface point has one colour whichever camera looks at it.
enum class Pattern {
  kFloorTiles,
  kCeilingTiles,
  kBricks,
  kWallpaper,
  kMarble,
  kDots,
  kCardboard,
  kChecker,
  kWood,
  kPoster,
  kStripes,
};

struct Material {
  Pattern pattern = Pattern::kChecker;
  Eigen::Vector3f colour_a = Eigen::Vector3f::Constant(0.8f);
  Eigen::Vector3f colour_b = Eigen::Vector3f::Constant(0.2f);
  std::uint32_t seed = 0;
};

// Reflectance in [0, 1] at surface coordinates (u_m, v_m). footprint_m is the size of one
// pixel on the surface: detail finer than about two footprints is faded out instead of
// aliasing (the procedural equivalent of mip-mapping).
Eigen::Vector3f albedo(const Material& material, double u_m, double v_m, double footprint_m);

// Smooth value noise in [0, 1] (quintic interpolation of hashed lattice values).
float valueNoise(double x, double y, std::uint32_t seed);

// Band-limited fractal noise: `octaves` octaves from base_frequency (cycles per metre), mean 0.5.
float fbm(double u_m, double v_m, double base_frequency, int octaves, std::uint32_t seed,
          double footprint_m);

}  // namespace carve::sim::internal
