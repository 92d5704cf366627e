#pragma once

#include <filesystem>

#include "carve_ros/core/common/point_cloud.h"

namespace carve::eval {

enum class PlyFormat { kAscii, kBinaryLittleEndian };

// PLY "vertex" element with x, y, z (float or double) and optional red, green, blue (uchar);
// other vertex properties and other elements are skipped. ascii and binary_little_endian.
// Throws carve::Error naming the file on anything else or on truncation.
PointCloud readPly(const std::filesystem::path& file);
// x, y, z as float, plus red, green, blue when the cloud has one colour per point (a cloud whose
// colours do not match its points is written without them); confidence is not written.
void writePly(const std::filesystem::path& file, const PointCloud& cloud,
              PlyFormat format = PlyFormat::kBinaryLittleEndian);

}  // namespace carve::eval
