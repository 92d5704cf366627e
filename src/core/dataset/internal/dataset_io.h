#pragma once

#include <cstdint>
#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include <Eigen/Geometry>
#include <opencv2/core.hpp>

#include "carve_ros/core/geometry/pinhole_camera.h"

namespace carve::dataset::internal {

// An 8-bit colour image in RGB order (throws carve::Error naming the file).
cv::Mat readRgb(const std::filesystem::path& file);

// A 16-bit depth PNG as CV_32FC1 metres: value / units_per_m; 0 (and 65535 when
// `max_is_invalid`) become 0 = invalid.
cv::Mat readDepthPng(const std::filesystem::path& file, double units_per_m, bool max_is_invalid);

// Intrinsics from a text file holding either a 3x3 K matrix (9 numbers) or "fx fy cx cy"
// (4 or more numbers, extras such as distortion ignored; 9 numbers are a matrix only when
// the last row is 0 0 1). Width/height are left 0.
geometry::PinholeCamera readIntrinsicsFile(const std::filesystem::path& file);

// A 4x4 row-major homogeneous matrix in a text file; nullopt when it is not finite (7-Scenes
// marks lost tracking with inf/nan poses).
std::optional<Eigen::Isometry3d> readPoseMatrix(const std::filesystem::path& file);

// All numbers in a text file.
std::vector<double> readNumbers(const std::filesystem::path& file);

// Seconds (as written in TUM files) to integer nanoseconds without float drift.
std::int64_t secondsToNs(double seconds);

// Index of the element of sorted `stamps_ns` nearest to `t_ns`, if within `max_dt_ns`
// (ties go to the earlier one).
std::optional<std::size_t> nearestStamp(const std::vector<std::int64_t>& stamps_ns,
                                        std::int64_t t_ns, std::int64_t max_dt_ns);

bool hasImageExtension(const std::filesystem::path& file);

}  // namespace carve::dataset::internal
