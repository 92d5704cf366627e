#pragma once

#include <cstdint>
#include <map>
#include <optional>
#include <string>
#include <vector>

#include <Eigen/Geometry>

namespace carve::stream {

struct TrajectoryEntry {
  std::int64_t keyframe_id = 0;
  std::int64_t stamp_ns = 0;
  std::int64_t index = 0;
  int window_id = 0;
  Eigen::Isometry3d T_W_C = Eigen::Isometry3d::Identity();  // chain units
};

// The chained keyframe poses in the global frame, one per keyframe (the output policy decides
// which window's pose a shared frame keeps).
class Trajectory {
 public:
  void set(const TrajectoryEntry& entry);  // inserts or replaces by keyframe id
  std::optional<TrajectoryEntry> find(std::int64_t keyframe_id) const;
  std::vector<TrajectoryEntry> entries() const;  // by keyframe id
  std::size_t size() const { return entries_.size(); }
  void clear() { entries_.clear(); }

  // TUM lines "stamp_s tx ty tz qx qy qz qw", translations multiplied by `scale`.
  std::string toTum(double scale = 1.0) const;

 private:
  std::map<std::int64_t, TrajectoryEntry> entries_;
};

}  // namespace carve::stream
