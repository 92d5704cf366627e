#pragma once

#include <array>
#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>

namespace carve {

using Rgb = std::array<std::uint8_t, 3>;

// The one point-cloud type of the core (mapping, eval, the tools and the ROS conversions): an
// unorganised cloud in one frame (the name of the variable says which: points_W, cloud_C), xyz in
// metres. `colors` and `confidence` are optional: empty, or one entry per point.
struct PointCloud {
  std::vector<Eigen::Vector3f> points;
  std::vector<Rgb> colors;
  std::vector<float> confidence;

  std::size_t size() const { return points.size(); }
  bool empty() const { return points.empty(); }
  bool hasColors() const { return !colors.empty(); }
  bool hasConfidence() const { return !confidence.empty(); }
  void reserve(std::size_t n);
  void clear();

  // Empty when consistent, else what is wrong ("colors has 3 entries, expected 5 (one per point)").
  std::string validate() const;

  // The cloud mapped by T_B_A (this cloud is in frame A, the result in frame B).
  PointCloud transformed(const Eigen::Isometry3d& T_B_A) const;
};

}  // namespace carve
