#pragma once

#include <array>
#include <cstdint>
#include <filesystem>
#include <vector>

#include <Eigen/Core>

namespace carve::eval {

// A plain point cloud: xyz (metres), optional colour (empty or one per point).
struct PointCloud {
  std::vector<Eigen::Vector3f> points;
  std::vector<std::array<std::uint8_t, 3>> colors;
  bool hasColors() const { return !colors.empty() && colors.size() == points.size(); }
};

enum class PlyFormat { kAscii, kBinaryLittleEndian };

// PLY "vertex" element with x, y, z (float or double) and optional red, green, blue (uchar);
// other vertex properties and other elements are skipped. ascii and binary_little_endian.
// Throws carve::Error naming the file on anything else or on truncation.
PointCloud readPly(const std::filesystem::path& file);
void writePly(const std::filesystem::path& file, const PointCloud& cloud,
              PlyFormat format = PlyFormat::kBinaryLittleEndian);

}  // namespace carve::eval
