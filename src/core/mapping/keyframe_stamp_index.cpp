#include "carve_ros/core/mapping/keyframe_stamp_index.h"

namespace carve::mapping {

void KeyframeStampIndex::add(std::int64_t stamp_ns, KeyframeId id) {
  order_.emplace_back(stamp_ns, id);
  by_stamp_[stamp_ns] = id;
}

void KeyframeStampIndex::keepNewest(std::size_t stored) {
  while (order_.size() > stored) {
    const auto [stamp_ns, id] = order_.front();
    order_.pop_front();
    const auto it = by_stamp_.find(stamp_ns);
    if (it != by_stamp_.end() && it->second == id) by_stamp_.erase(it);
  }
}

std::optional<KeyframeId> KeyframeStampIndex::find(std::int64_t stamp_ns) const {
  const auto it = by_stamp_.find(stamp_ns);
  if (it == by_stamp_.end()) return std::nullopt;
  return it->second;
}

KeyframeStampIndex::Resolved KeyframeStampIndex::resolve(
    const KeyframePoseCorrection& correction_W) const {
  Resolved resolved;
  for (std::size_t i = 0; i < correction_W.size(); ++i) {
    const auto id = find(correction_W.stamps_ns[i]);
    if (!id) {
      ++resolved.unknown;
      continue;
    }
    resolved.T_W_C_by_id[*id] = correction_W.T_M_C[i];
  }
  return resolved;
}

std::size_t KeyframeStampIndex::holdLatePoses(const KeyframePoseCorrection& correction_W) {
  std::size_t held = 0;
  for (std::size_t i = 0; i < correction_W.size(); ++i) {
    const std::int64_t stamp_ns = correction_W.stamps_ns[i];
    if (!order_.empty() && stamp_ns <= order_.back().first) continue;
    if (by_stamp_.count(stamp_ns) > 0) continue;
    late_[stamp_ns] = correction_W.T_M_C[i];
    ++held;
  }
  while (late_.size() > kMaxLatePoses) late_.erase(late_.begin());
  return held;
}

std::optional<Eigen::Isometry3d> KeyframeStampIndex::takeLatePose(std::int64_t stamp_ns) {
  std::optional<Eigen::Isometry3d> pose;
  const auto it = late_.find(stamp_ns);
  if (it != late_.end()) pose = it->second;
  late_.erase(late_.begin(), late_.upper_bound(stamp_ns));
  return pose;
}

void KeyframeStampIndex::clear() {
  order_.clear();
  by_stamp_.clear();
  late_.clear();
}

}  // namespace carve::mapping
