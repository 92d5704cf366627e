#pragma once

#include <optional>
#include <string>
#include <utility>
#include <vector>

#include <Eigen/Geometry>

#include "carve_ros/core/stream/pipeline.h"

namespace carve::stream {

// How the published map frame sits on the pipeline's chain frame (the first camera's optical
// frame: z forward, y down, which rviz's grid and a 2D projection cannot use).
enum class MapAlignment {
  kGravity,  // REP 103 axes at the first camera: z up (estimated), x its horizontal view
  kOdom,     // coincides with the odom frame at the first frame (REP 105 map/odom start equal)
  kCamera,   // the first camera's optical frame itself
};
// {"gravity", "odom", "camera"}.
const std::vector<std::pair<std::string, MapAlignment>>& mapAlignmentNames();
MapAlignment mapAlignmentFromName(const std::string& name);  // throws carve::Error listing names
std::string mapAlignmentName(MapAlignment mode);

// The map <- chain transform, fixed by the first window of each chain (the chain frame is
// re-defined after a reset or a broken chain) and constant afterwards: a map frame never moves.
class MapAnchor {
 public:
  explicit MapAnchor(MapAlignment mode) : mode_(mode) {}

  // Fixes the anchor when `window` starts a chain (or nothing is anchored yet). kGravity: up from
  // `up_in_first_camera` when given (an accelerometer's, see geometry/accelerometer_gravity.h:
  // a unit-or-not vector in the optical frame of the window's first output frame), else from the
  // window's camera axes, snapped to its horizontal surfaces; x is the first camera's viewing
  // direction made horizontal either way. kOdom: T_odom_C of the window's first output frame;
  // without it the chain is anchored by gravity (the same up sources) and false returned.
  // Throws carve::Error for an up vector that is not finite or has zero length.
  bool observe(const WindowResult& window,
               const std::optional<Eigen::Isometry3d>& T_odom_first_camera = std::nullopt,
               const std::optional<Eigen::Vector3d>& up_in_first_camera = std::nullopt);
  bool anchored() const { return T_map_chain_.has_value(); }
  // Identity until anchored.
  Eigen::Isometry3d T_map_chain() const;
  MapAlignment mode() const { return mode_; }
  // Horizontal-surface normals that confirmed the last gravity estimate (0: poses only).
  int supportingNormals() const { return supporting_normals_; }
  // Where the anchor's up came from: "imu" (observe's up vector), "images" (camera axes and
  // horizontal surfaces), or "none" (not anchored, or anchored without gravity: camera, odom).
  const std::string& upSource() const { return up_source_; }
  void reset() {
    T_map_chain_.reset();
    up_source_ = "none";
  }

 private:
  void anchorToGravity(const WindowResult& window,
                       const std::optional<Eigen::Vector3d>& up_in_first_camera);

  MapAlignment mode_;
  std::optional<Eigen::Isometry3d> T_map_chain_;
  int supporting_normals_ = 0;
  std::string up_source_ = "none";
};

}  // namespace carve::stream
