#pragma once

#include <cstddef>
#include <cstdint>
#include <vector>

#include <Eigen/Geometry>

namespace carve::mapping {

// A pose as a message carries it, unchecked: a position and a quaternion (x, y, z, w).
struct PoseFields {
  Eigen::Vector3d position = Eigen::Vector3d::Zero();
  Eigen::Vector4d orientation_xyzw = Eigen::Vector4d(0.0, 0.0, 0.0, 1.0);
};

// A global correction of keyframe poses (a loop closure, a re-levelling) as MapCorrection
// carries it: the keyframes named by the image stamps of their clouds, each with its corrected
// pose T_M_C (the correction's frame M <- camera optical). The map re-poses the keyframes it holds
// (KeyframeStampIndex::resolve, OctomapMapper::updatePoses).
struct KeyframePoseCorrection {
  // |q|^2 may differ from 1 by this much (the tolerance tf2 applies to the transforms it takes).
  static constexpr double kQuaternionTolerance = 0.01;

  std::vector<std::int64_t> stamps_ns;
  std::vector<Eigen::Isometry3d> T_M_C;  // one per stamp

  // Checks the fields as they came and builds the correction: as many poses as stamps, no stamp
  // twice, every value finite, every quaternion of unit norm within kQuaternionTolerance (then
  // normalised). Throws carve::Error naming the field as MapCorrection names it
  // ("keyframe_stamps", "poses[3].orientation") with what was expected and what came.
  static KeyframePoseCorrection fromFields(const std::vector<std::int64_t>& stamps_ns,
                                           const std::vector<PoseFields>& poses);

  // The same correction in another frame W: T_W_C = T_W_M * T_M_C.
  KeyframePoseCorrection transformed(const Eigen::Isometry3d& T_W_M) const;

  std::size_t size() const { return stamps_ns.size(); }
};

}  // namespace carve::mapping
