#include "carve_ros/core/stream/trajectory.h"

#include <cstdio>

#include <Eigen/Geometry>

namespace carve::stream {

void Trajectory::set(const TrajectoryEntry& entry) {
  entries_[entry.keyframe_id] = entry;
  if (max_length_ == 0) return;
  while (entries_.size() > max_length_) {
    entries_.erase(entries_.begin());
    ++dropped_;
  }
}

std::optional<TrajectoryEntry> Trajectory::find(std::int64_t keyframe_id) const {
  const auto it = entries_.find(keyframe_id);
  if (it == entries_.end()) return std::nullopt;
  return it->second;
}

std::vector<TrajectoryEntry> Trajectory::entries() const {
  std::vector<TrajectoryEntry> out;
  out.reserve(entries_.size());
  for (const auto& [id, e] : entries_) out.push_back(e);
  return out;
}

std::string Trajectory::toTum(double scale) const {
  std::string out;
  char line[256];
  for (const auto& [id, e] : entries_) {
    const Eigen::Quaterniond q(e.T_W_C.linear());
    const Eigen::Vector3d t = e.T_W_C.translation() * scale;
    std::snprintf(line, sizeof(line), "%.9f %.9f %.9f %.9f %.9f %.9f %.9f %.9f\n",
                  static_cast<double>(e.stamp_ns) * 1e-9, t.x(), t.y(), t.z(), q.x(), q.y(), q.z(),
                  q.w());
    out += line;
  }
  return out;
}

}  // namespace carve::stream
