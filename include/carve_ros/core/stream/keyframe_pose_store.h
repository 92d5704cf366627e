#pragma once

#include <cstddef>
#include <cstdint>
#include <map>
#include <optional>
#include <vector>

#include <Eigen/Geometry>

#include "carve_ros/core/common/trajectory.h"

namespace carve::stream {

// One keyframe's chained pose and where it came from.
struct KeyframePose {
  std::int64_t keyframe_id = 0;
  std::int64_t stamp_ns = 0;
  std::int64_t index = 0;
  int window_id = 0;
  Eigen::Isometry3d T_W_C = Eigen::Isometry3d::Identity();  // chain units
};

// The chained keyframe poses in the global frame, one per keyframe id (the output policy decides
// which window's pose a shared frame keeps; a later set() replaces). Bounded when max_length > 0:
// only the newest max_length entries (by keyframe id) are kept, so a long run does not grow it
// forever; 0 keeps them all (the offline tool writes the whole trajectory). Export with
// toTrajectory(); files go through eval's TUM writer, not through here.
class KeyframePoseStore {
 public:
  explicit KeyframePoseStore(std::size_t max_length = 0) : max_length_(max_length) {}

  // Inserts or replaces by keyframe id; then drops the oldest ids beyond max_length (an entry
  // older than all kept ones in a full store is dropped at once).
  void set(const KeyframePose& entry);
  std::optional<KeyframePose> find(std::int64_t keyframe_id) const;
  std::vector<KeyframePose> entries() const;  // by keyframe id
  std::size_t size() const { return entries_.size(); }
  std::size_t maxLength() const { return max_length_; }
  std::uint64_t numDropped() const { return dropped_; }  // entries dropped by the bound
  void clear() { entries_.clear(); }

  // The kept poses by keyframe id as a carve::Trajectory (stamp_ns * 1e-9 s), translations
  // multiplied by `scale` (chain units -> metres).
  Trajectory toTrajectory(double scale = 1.0) const;

 private:
  std::size_t max_length_ = 0;
  std::uint64_t dropped_ = 0;
  std::map<std::int64_t, KeyframePose> entries_;
};

}  // namespace carve::stream
