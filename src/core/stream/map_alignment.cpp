#include "carve_ros/core/stream/map_alignment.h"

#include <string>

#include "carve_ros/core/common/enum_names.h"
#include "carve_ros/core/common/error.h"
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
                        const std::optional<Eigen::Isometry3d>& T_odom_first_camera,
                        const std::optional<Eigen::Vector3d>& up_in_first_camera) {
  if (up_in_first_camera &&
      (!up_in_first_camera->allFinite() || up_in_first_camera->norm() < 1e-9)) {
    throw Error("map anchor: up vector (" + std::to_string(up_in_first_camera->x()) + ", " +
                std::to_string(up_in_first_camera->y()) + ", " +
                std::to_string(up_in_first_camera->z()) + "), expected finite and non-zero");
  }
  if (window.rejected || window.frames.empty()) return anchored();
  if (anchored() && !window.first_in_chain) return true;
  const Eigen::Isometry3d& T_chain_C0 = window.frames.front().T_W_C;
  switch (mode_) {
    case MapAlignment::kCamera:
      T_map_chain_ = T_chain_C0.inverse();
      up_source_ = "none";
      break;
    case MapAlignment::kOdom:
      if (T_odom_first_camera) {
        T_map_chain_ = *T_odom_first_camera * T_chain_C0.inverse();
        up_source_ = "none";
        break;
      }
      // No odometry at the first frame: better level than tilted.
      anchorToGravity(window, up_in_first_camera);
      return false;
    case MapAlignment::kGravity:
      anchorToGravity(window, up_in_first_camera);
      break;
  }
  return true;
}

void MapAnchor::anchorToGravity(const WindowResult& window,
                                const std::optional<Eigen::Vector3d>& up_in_first_camera) {
  const Eigen::Isometry3d& T_chain_C0 = window.frames.front().T_W_C;
  if (up_in_first_camera) {
    // The accelerometer's up is taken as it is: better than the images' (no roll assumption,
    // no horizontal surfaces needed), so not snapped to the normals.
    supporting_normals_ = 0;
    up_source_ = "imu";
    T_map_chain_ = geometry::gravityAlignedFrame(
        T_chain_C0, (T_chain_C0.linear() * up_in_first_camera->normalized()).normalized());
    return;
  }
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
  up_source_ = "images";
  T_map_chain_ = geometry::gravityAlignedFrame(T_chain_C0, refined.up);
}

Eigen::Isometry3d MapAnchor::T_map_chain() const {
  return T_map_chain_.value_or(Eigen::Isometry3d::Identity());
}

}  // namespace carve::stream
