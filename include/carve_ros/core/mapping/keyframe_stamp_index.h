#pragma once

#include <cstddef>
#include <cstdint>
#include <deque>
#include <map>
#include <optional>
#include <unordered_map>
#include <utility>

#include <Eigen/Geometry>

#include "carve_ros/core/mapping/keyframe_cloud_store.h"
#include "carve_ros/core/mapping/keyframe_pose_correction.h"

namespace carve::mapping {

// The keyframes a map holds, by the image stamps of their clouds: a correction names keyframes
// by stamp (MapCorrection), the map by KeyframeId. Bounded by the map's store: the store drops
// its oldest keyframes first (KeyframeCloudStore, under max_bytes) and never the one just added,
// so keepNewest(store size) after each insert forgets exactly the keyframes it dropped, and the
// index never holds more entries than the store (a few dozen bytes each).
//
// A correction may also name keyframes whose clouds are still on their way (waiting for TF when
// the loop closed): holdLatePoses keeps its poses for stamps newer than the last keyframe added
// (at most kMaxLatePoses), and takeLatePose hands one to the insertion of its cloud, so that cloud
// goes in corrected instead of at the pose TF had for it before the correction. Not thread-safe.
class KeyframeStampIndex {
 public:
  // The correction's poses by keyframe id, for OctomapMapper::updatePoses.
  struct Resolved {
    std::map<KeyframeId, Eigen::Isometry3d> T_W_C_by_id;
    std::size_t unknown = 0;  // stamps of keyframes this index does not hold
  };
  static constexpr std::size_t kMaxLatePoses = 256;

  // Records the keyframe just inserted (ids in insertion order). A stamp added again (a bag
  // replayed into a kept map) names the newer keyframe from then on.
  void add(std::int64_t stamp_ns, KeyframeId id);
  // Forgets the oldest entries beyond the newest `stored` (call it with the store's size after
  // each insert).
  void keepNewest(std::size_t stored);
  std::optional<KeyframeId> find(std::int64_t stamp_ns) const;
  // The correction's poses (already in the map's frame) by the ids of the keyframes held; the
  // other stamps are counted, not moved.
  Resolved resolve(const KeyframePoseCorrection& correction_W) const;
  // Keeps the correction's poses of stamps newer than the last keyframe added (replacing older
  // poses of the same stamps); beyond kMaxLatePoses the newest stamps are kept. Returns how many
  // it holds from this correction.
  std::size_t holdLatePoses(const KeyframePoseCorrection& correction_W);
  // The held pose of `stamp_ns`, if any; forgets it and every held pose of an older stamp (their
  // clouds came without it, or never will).
  std::optional<Eigen::Isometry3d> takeLatePose(std::int64_t stamp_ns);
  std::size_t latePoses() const { return late_.size(); }

  std::size_t size() const { return order_.size(); }
  void clear();

 private:
  std::deque<std::pair<std::int64_t, KeyframeId>> order_;  // insertion order
  std::unordered_map<std::int64_t, KeyframeId> by_stamp_;  // the newest id of each stamp
  std::map<std::int64_t, Eigen::Isometry3d> late_;         // held poses by stamp
};

}  // namespace carve::mapping
