#include "carve_ros/core/stream/map_alignment.h"

#include "carve_ros/core/common/enum_names.h"
#include "carve_ros/core/geometry/gravity.h"
#include "carve_ros/core/geometry/surface_normals.h"

namespace carve::stream {
namespace {
constexpr int kNormalStridePx = 4;
}  // namespace

const std::vector<std::pair<std::string, MapAlignment>>& mapAlignmentNames() {
  static const std::vector<std::pair<std::string, MapAlignment>> kNames = {
      {"gravity", MapAlignment::kGravity},
      {"odom", MapAlignment::kOdom},
      {"camera", MapAlignment::kCamera}};
  return kNames;
}

MapAlignment mapAlignmentFromName(const std::string& name) {
  return enumFromName(mapAlignmentNames(), name, "map alignment");
}

std::string mapAlignmentName(MapAlignment mode) { return enumName(mapAlignmentNames(), mode); }

bool MapAnchor::observe(const WindowResult& window,
                        const std::optional<Eigen::Isometry3d>& T_odom_first_camera) {
  if (window.rejected || window.frames.empty()) return anchored();
  if (anchored() && !window.first_in_chain) return true;
  const Eigen::Isometry3d& T_chain_C0 = window.frames.front().T_W_C;
  switch (mode_) {
    case MapAlignment::kCamera:
      T_map_chain_ = T_chain_C0.inverse();
      break;
    case MapAlignment::kOdom:
      if (T_odom_first_camera) {
        T_map_chain_ = *T_odom_first_camera * T_chain_C0.inverse();
        break;
      }
      anchorToGravity(window);  // no odometry at the first frame: better level than tilted
      return false;
    case MapAlignment::kGravity:
      anchorToGravity(window);
      break;
  }
  return true;
}

void MapAnchor::anchorToGravity(const WindowResult& window) {
  std::vector<Eigen::Isometry3d> poses;
  std::vector<Eigen::Vector3d> normals;
  for (const auto& frame : window.frames) {
    poses.push_back(frame.T_W_C);
    if (frame.depth.empty()) continue;
    const auto n =
        geometry::surfaceNormals(frame.depth, frame.camera, frame.T_W_C, kNormalStridePx);
    normals.insert(normals.end(), n.begin(), n.end());
  }
  const auto refined =
      geometry::refineUpWithNormals(geometry::estimateUpFromCameras(poses), normals);
  supporting_normals_ = refined.supporting_normals;
  T_map_chain_ = geometry::gravityAlignedFrame(window.frames.front().T_W_C, refined.up);
}

Eigen::Isometry3d MapAnchor::T_map_chain() const {
  return T_map_chain_.value_or(Eigen::Isometry3d::Identity());
}

}  // namespace carve::stream
