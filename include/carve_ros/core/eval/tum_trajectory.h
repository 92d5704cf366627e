#pragma once

#include <cstddef>
#include <filesystem>
#include <string>
#include <utility>
#include <vector>

#include "carve_ros/core/common/trajectory.h"

// The TUM RGB-D benchmark's trajectory tools on carve::Trajectory: its file format and its
// associate.py.
namespace carve::eval {

// TUM format: "timestamp tx ty tz qx qy qz qw" per line, '#' comments. Throws carve::Error
// naming the file and line on malformed input; the result is sorted by stamp.
Trajectory readTumTrajectory(const std::filesystem::path& file);
// The one TUM writer: a '#' header line, then stamps as formatTumStamp, the rest with 9 decimals
// and qw >= 0.
void writeTumTrajectory(const std::filesystem::path& file, const Trajectory& trajectory);
// A stamp as writeTumTrajectory writes it (seconds, 6 decimals): what reports quote to match
// trajectory.tum lines exactly.
std::string formatTumStamp(double stamp_s);

// Index pairs (a, b) with |a.stamp - b.stamp| <= max_dt_s, matched one-to-one greedily by
// smallest time difference (as the TUM benchmark's associate.py), sorted by a's stamp.
std::vector<std::pair<std::size_t, std::size_t>> associate(const Trajectory& a, const Trajectory& b,
                                                           double max_dt_s = 0.02);

}  // namespace carve::eval
