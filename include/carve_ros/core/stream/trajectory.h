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
// which window's pose a shared frame keeps). Bounded when max_length > 0: only the newest
// max_length entries (by keyframe id) are kept, so a long run does not grow it forever; 0 keeps
// them all (the offline tool writes the whole trajectory).
class Trajectory {
 public:
  explicit Trajectory(std::size_t max_length = 0) : max_length_(max_length) {}

  // Inserts or replaces by keyframe id; then drops the oldest ids beyond max_length (an entry
  // older than all kept ones in a full trajectory is dropped at once).
  void set(const TrajectoryEntry& entry);
  std::optional<TrajectoryEntry> find(std::int64_t keyframe_id) const;
  std::vector<TrajectoryEntry> entries() const;  // by keyframe id
  std::size_t size() const { return entries_.size(); }
  std::size_t maxLength() const { return max_length_; }
  std::uint64_t numDropped() const { return dropped_; }  // entries dropped by the bound
  void clear() { entries_.clear(); }

  // TUM lines "stamp_s tx ty tz qx qy qz qw", translations multiplied by `scale`.
  std::string toTum(double scale = 1.0) const;

 private:
  std::size_t max_length_ = 0;
  std::uint64_t dropped_ = 0;
  std::map<std::int64_t, TrajectoryEntry> entries_;
};

}  // namespace carve::stream
