#pragma once

#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>

namespace carve::sim {

// Where a ray meets the scene.
struct SimHit {
  double distance_m = 0.0;  // along the normalised ray direction
  int surface_id = -1;      // see SimScene::surfaceName
  Eigen::Vector3d point_W = Eigen::Vector3d::Zero();
  Eigen::Vector3d normal_W = Eigen::Vector3d::Zero();  // fixed per surface, into free space
  Eigen::Vector2d uv_m = Eigen::Vector2d::Zero();      // texture coordinates on the surface
};

// A ground-truth point on a visible surface (one not buried in another solid).
struct SurfacePoint {
  Eigen::Vector3d point_W;
  Eigen::Vector3d normal_W;
  Eigen::Vector3f rgb;  // shaded colour in [0, 1], as the renderer sees it
  int surface_id;
};

// The built-in indoor room, world frame z up, metres: a 6 m x 5 m x 2.8 m room centred on the
// origin in x/y with the floor at z = 0, furnished with boxes (one rotated), a cabinet, a table,
// a pillar and a poster, each with its own procedural texture. Lit by one point light plus
// ambient (Lambert, hard shadows): colours do not depend on the viewpoint, so photometric
// consistency holds between views. Cheap to copy (the geometry is shared and immutable).
class SimScene {
 public:
  struct Config {
    std::uint32_t seed = 0;  // varies the textures; the layout is fixed
    bool shadows = true;
    std::string validate() const { return ""; }
  };

  SimScene();  // default Config
  explicit SimScene(const Config& config);

  // The first surface along origin_W + t * direction_W (t > 0); direction need not be unit.
  std::optional<SimHit> raycast(const Eigen::Vector3d& origin_W,
                                const Eigen::Vector3d& direction_W) const;

  // Lit colour in [0, 1] of a hit; footprint_m = the pixel's size on the surface (texture
  // detail finer than that is faded instead of aliased).
  Eigen::Vector3f shade(const SimHit& hit, double footprint_m) const;

  // The room's inner box: every surface lies in it.
  Eigen::AlignedBox3d bounds() const;

  // True inside the room and outside every solid object.
  bool isFree(const Eigen::Vector3d& point_W) const;

  // Points on every visible surface on a grid no coarser than spacing_m (for map and point
  // cloud evaluation). Throws carve::Error for spacing_m outside [0.005, 1] m.
  std::vector<SurfacePoint> sampleSurfacePoints(double spacing_m) const;

  int surfaceCount() const;
  const std::string& surfaceName(int surface_id) const;  // "floor", "wall_x_max", "crate", ...
  int surfaceId(const std::string& name) const;          // throws carve::Error listing names

  Eigen::Vector3d lightPosition() const;

 private:
  struct Impl;
  std::shared_ptr<const Impl> impl_;
};

}  // namespace carve::sim
