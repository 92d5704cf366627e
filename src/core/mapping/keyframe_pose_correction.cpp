#include "carve_ros/core/mapping/keyframe_pose_correction.h"

#include <cmath>
#include <sstream>
#include <string>
#include <unordered_map>

#include "carve_ros/core/common/error.h"

namespace carve::mapping {
namespace {

std::string poseField(std::size_t i, const char* part) {
  return "poses[" + std::to_string(i) + "]." + part;
}

template <typename Vector>
std::string describe(const Vector& v) {
  std::ostringstream out;
  out << "(";
  for (int k = 0; k < v.size(); ++k) out << (k ? ", " : "") << v[k];
  out << ")";
  return out.str();
}

}  // namespace

KeyframePoseCorrection KeyframePoseCorrection::fromFields(
    const std::vector<std::int64_t>& stamps_ns, const std::vector<PoseFields>& poses) {
  if (poses.size() != stamps_ns.size()) {
    throw Error("poses: " + std::to_string(poses.size()) + " poses for " +
                std::to_string(stamps_ns.size()) + " keyframe_stamps, expected one pose per stamp");
  }
  KeyframePoseCorrection correction;
  correction.stamps_ns.reserve(stamps_ns.size());
  correction.T_M_C.reserve(poses.size());
  std::unordered_map<std::int64_t, std::size_t> first_index;
  first_index.reserve(stamps_ns.size());
  for (std::size_t i = 0; i < stamps_ns.size(); ++i) {
    const auto [it, inserted] = first_index.emplace(stamps_ns[i], i);
    if (!inserted) {
      throw Error("keyframe_stamps[" + std::to_string(i) + "]: " + std::to_string(stamps_ns[i]) +
                  " ns repeats keyframe_stamps[" + std::to_string(it->second) +
                  "], expected each keyframe once");
    }
    const PoseFields& pose = poses[i];
    if (!pose.position.allFinite()) {
      throw Error(poseField(i, "position") + ": " + describe(pose.position) +
                  ", expected finite values");
    }
    if (!pose.orientation_xyzw.allFinite()) {
      throw Error(poseField(i, "orientation") + ": " + describe(pose.orientation_xyzw) +
                  ", expected finite values");
    }
    const double norm2 = pose.orientation_xyzw.squaredNorm();
    if (!(std::abs(norm2 - 1.0) <= kQuaternionTolerance)) {
      std::ostringstream what;
      what << poseField(i, "orientation") << ": " << describe(pose.orientation_xyzw)
           << " has |q|^2 " << norm2 << ", expected a unit quaternion (|q|^2 = 1 +- "
           << kQuaternionTolerance << ")";
      throw Error(what.str());
    }
    const Eigen::Vector4d& q = pose.orientation_xyzw;
    Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
    T.linear() = Eigen::Quaterniond(q[3], q[0], q[1], q[2]).normalized().toRotationMatrix();
    T.translation() = pose.position;
    correction.stamps_ns.push_back(stamps_ns[i]);
    correction.T_M_C.push_back(T);
  }
  return correction;
}

KeyframePoseCorrection KeyframePoseCorrection::transformed(const Eigen::Isometry3d& T_W_M) const {
  KeyframePoseCorrection out;
  out.stamps_ns = stamps_ns;
  out.T_M_C.reserve(T_M_C.size());
  for (const Eigen::Isometry3d& T : T_M_C) out.T_M_C.push_back(T_W_M * T);
  return out;
}

}  // namespace carve::mapping
