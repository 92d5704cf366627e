#include "carve_ros/core/eval/tum_trajectory.h"

#include <algorithm>
#include <cmath>
#include <fstream>
#include <iomanip>
#include <sstream>

#include "carve_ros/core/common/error.h"

namespace carve::eval {

Trajectory readTumTrajectory(const std::filesystem::path& file) {
  std::ifstream in(file);
  if (!in) throw Error("cannot open trajectory file " + file.string());
  Trajectory trajectory;
  std::string line;
  int number = 0;
  while (std::getline(in, line)) {
    ++number;
    std::replace(line.begin(), line.end(), ',', ' ');
    const auto first = line.find_first_not_of(" \t\r");
    if (first == std::string::npos || line[first] == '#') continue;
    std::istringstream fields(line);
    double v[8];
    int count = 0;
    for (std::string token; count < 8 && fields >> token; ++count) {
      char* end = nullptr;
      v[count] = std::strtod(token.c_str(), &end);
      if (end == token.c_str() || *end != '\0' || !std::isfinite(v[count])) {
        throw Error(file.string() + " line " + std::to_string(number) +
                    ": expected a finite number, got '" + token + "'");
      }
    }
    if (count != 8) {
      throw Error(file.string() + " line " + std::to_string(number) +
                  ": expected 8 fields 'timestamp tx ty tz qx qy qz qw', got " +
                  std::to_string(count));
    }
    const Eigen::Quaterniond q(v[7], v[4], v[5], v[6]);
    if (!(q.norm() > 1e-6)) {
      throw Error(file.string() + " line " + std::to_string(number) + ": zero quaternion");
    }
    StampedPose pose;
    pose.stamp_s = v[0];
    pose.T_W_C.linear() = q.normalized().toRotationMatrix();
    pose.T_W_C.translation() = Eigen::Vector3d(v[1], v[2], v[3]);
    trajectory.push_back(pose);
  }
  std::stable_sort(
      trajectory.begin(), trajectory.end(),
      [](const StampedPose& a, const StampedPose& b) { return a.stamp_s < b.stamp_s; });
  return trajectory;
}

std::string formatTumStamp(double stamp_s) {
  std::ostringstream out;
  out << std::fixed << std::setprecision(6) << stamp_s;
  return out.str();
}

void writeTumTrajectory(const std::filesystem::path& file, const Trajectory& trajectory) {
  std::ofstream out(file);
  if (!out) throw Error("cannot write trajectory file " + file.string());
  out << "# timestamp tx ty tz qx qy qz qw\n";
  for (const auto& pose : trajectory) {
    Eigen::Quaterniond q(pose.T_W_C.linear());
    if (q.w() < 0.0) q.coeffs() *= -1.0;
    const Eigen::Vector3d t = pose.T_W_C.translation();
    out << formatTumStamp(pose.stamp_s) << std::fixed << std::setprecision(9) << ' ' << t.x() << ' '
        << t.y() << ' ' << t.z() << ' ' << q.x() << ' ' << q.y() << ' ' << q.z() << ' ' << q.w()
        << '\n';
  }
  if (!out) throw Error("failed writing trajectory file " + file.string());
}

std::vector<std::pair<std::size_t, std::size_t>> associate(const Trajectory& a, const Trajectory& b,
                                                           double max_dt_s) {
  struct Candidate {
    double dt;
    std::size_t i, j;
  };
  std::vector<Candidate> candidates;
  std::size_t start = 0;
  for (std::size_t i = 0; i < a.size(); ++i) {
    while (start < b.size() && b[start].stamp_s < a[i].stamp_s - max_dt_s) ++start;
    for (std::size_t j = start; j < b.size() && b[j].stamp_s <= a[i].stamp_s + max_dt_s; ++j) {
      candidates.push_back({std::abs(a[i].stamp_s - b[j].stamp_s), i, j});
    }
  }
  std::stable_sort(candidates.begin(), candidates.end(),
                   [](const Candidate& x, const Candidate& y) { return x.dt < y.dt; });
  std::vector<bool> used_a(a.size(), false), used_b(b.size(), false);
  std::vector<std::pair<std::size_t, std::size_t>> pairs;
  for (const auto& c : candidates) {
    if (used_a[c.i] || used_b[c.j]) continue;
    used_a[c.i] = used_b[c.j] = true;
    pairs.emplace_back(c.i, c.j);
  }
  std::sort(pairs.begin(), pairs.end());
  return pairs;
}

}  // namespace carve::eval
