#include "carve_ros/core/stream/keyframe_pose_store.h"

namespace carve::stream {

void KeyframePoseStore::set(const KeyframePose& entry) {
  entries_[entry.keyframe_id] = entry;
  if (max_length_ == 0) return;
  while (entries_.size() > max_length_) {
    entries_.erase(entries_.begin());
    ++dropped_;
  }
}

std::optional<KeyframePose> KeyframePoseStore::find(std::int64_t keyframe_id) const {
  const auto it = entries_.find(keyframe_id);
  if (it == entries_.end()) return std::nullopt;
  return it->second;
}

std::vector<KeyframePose> KeyframePoseStore::entries() const {
  std::vector<KeyframePose> out;
  out.reserve(entries_.size());
  for (const auto& [id, e] : entries_) out.push_back(e);
  return out;
}

Trajectory KeyframePoseStore::toTrajectory(double scale) const {
  Trajectory out;
  out.reserve(entries_.size());
  for (const auto& [id, e] : entries_) {
    StampedPose pose;
    pose.stamp_s = static_cast<double>(e.stamp_ns) * 1e-9;
    pose.T_W_C = e.T_W_C;
    pose.T_W_C.translation() *= scale;
    out.push_back(pose);
  }
  return out;
}

}  // namespace carve::stream
