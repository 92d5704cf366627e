#include "carve_ros/core/sim/sim_scene.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <sstream>

#include "carve_ros/core/common/error.h"
#include "internal/procedural_texture.h"
#include "internal/ray_primitives.h"

namespace carve::sim {

using internal::Box;
using internal::Cylinder;
using internal::Material;
using internal::Pattern;
using internal::PrimitiveHit;

struct SimScene::Impl {
  struct Surface {
    std::string name;
    Material material;
  };

  Config config;
  Eigen::AlignedBox3d room;
  Eigen::Vector3d light_W;
  std::vector<Surface> surfaces;
  std::vector<Box> boxes;
  std::vector<Cylinder> cylinders;
  // Objects that stand together share a bounding box, so most rays test a few boxes only.
  struct Group {
    Eigen::AlignedBox3d bounds;
    std::vector<int> boxes;
    std::vector<int> cylinders;
  };
  std::vector<Group> groups;
  double objects_top_m = 0.0;  // nothing but walls and ceiling above this height

  static constexpr double kAmbient = 0.38;
  static constexpr double kDiffuse = 1.25;
  static constexpr double kFalloff = 0.06;  // 1 / (1 + k d^2)

  int addSurface(const std::string& name, Pattern pattern, const Eigen::Vector3f& a,
                 const Eigen::Vector3f& b) {
    const auto id = static_cast<int>(surfaces.size());
    Material m;
    m.pattern = pattern;
    m.colour_a = a;
    m.colour_b = b;
    m.seed = config.seed * 7919u + static_cast<std::uint32_t>(id) * 104729u + 1u;
    surfaces.push_back({name, m});
    return id;
  }

  void addBox(int surface_id, const Eigen::Vector3d& centre, const Eigen::Vector3d& half,
              double yaw_rad = 0.0) {
    Box box;
    box.centre = centre;
    box.half = half;
    box.cos_yaw = std::cos(yaw_rad);
    box.sin_yaw = std::sin(yaw_rad);
    box.surface_id = surface_id;
    boxes.push_back(box);
    Eigen::AlignedBox3d bounds;
    for (int corner = 0; corner < 8; ++corner) {
      const Eigen::Vector3d c_L((corner & 1) ? half.x() : -half.x(),
                                (corner & 2) ? half.y() : -half.y(),
                                (corner & 4) ? half.z() : -half.z());
      bounds.extend(centre + box.toWorld(c_L));
    }
    addToGroup(bounds, static_cast<int>(boxes.size()) - 1, -1);
  }

  // Starts a new group for the next objects added.
  void newGroup() { groups.emplace_back(); }

  void addToGroup(const Eigen::AlignedBox3d& bounds, int box, int cylinder) {
    if (groups.empty()) newGroup();
    Group& g = groups.back();
    if (g.boxes.empty() && g.cylinders.empty()) g.bounds.setEmpty();
    g.bounds.extend(bounds.min() - Eigen::Vector3d::Constant(1e-6));
    g.bounds.extend(bounds.max() + Eigen::Vector3d::Constant(1e-6));
    if (box >= 0) g.boxes.push_back(box);
    if (cylinder >= 0) g.cylinders.push_back(cylinder);
    objects_top_m = std::max(objects_top_m, bounds.max().z());
  }

  explicit Impl(const Config& c) : config(c) {
    room = Eigen::AlignedBox3d(Eigen::Vector3d(-3.0, -2.5, 0.0), Eigen::Vector3d(3.0, 2.5, 2.8));
    light_W = Eigen::Vector3d(0.3, 0.2, 2.45);
    using C = Eigen::Vector3f;
    // Room faces first: ids 0..5 follow roomFaceId().
    addSurface("floor", Pattern::kFloorTiles, C(0.78f, 0.72f, 0.62f), C(0.42f, 0.36f, 0.3f));
    addSurface("ceiling", Pattern::kCeilingTiles, C(0.9f, 0.9f, 0.86f), C(0.5f, 0.5f, 0.5f));
    addSurface("wall_x_min", Pattern::kWallpaper, C(0.8f, 0.75f, 0.6f), C(0.35f, 0.45f, 0.4f));
    addSurface("wall_x_max", Pattern::kBricks, C(0.66f, 0.27f, 0.18f), C(0.45f, 0.22f, 0.16f));
    addSurface("wall_y_min", Pattern::kDots, C(0.88f, 0.85f, 0.74f), C(0.2f, 0.2f, 0.2f));
    addSurface("wall_y_max", Pattern::kMarble, C(0.35f, 0.55f, 0.75f), C(0.65f, 0.8f, 0.6f));

    newGroup();
    const int crate = addSurface("crate", Pattern::kCardboard, C(0.66f, 0.48f, 0.3f), C(0, 0, 0));
    addBox(crate, {2.1, 1.6, 0.3}, {0.4, 0.35, 0.3});
    const int small =
        addSurface("small_box", Pattern::kChecker, C(0.95f, 0.85f, 0.2f), C(0.15f, 0.2f, 0.55f));
    addBox(small, {2.0, 1.55, 0.75}, {0.2, 0.18, 0.15}, 0.35);
    newGroup();
    const int tall = addSurface("tall_box", Pattern::kDots, C(0.22f, 0.28f, 0.4f), C(0, 0, 0));
    addBox(tall, {-2.0, -1.55, 0.6}, {0.35, 0.3, 0.6}, 0.5);
    newGroup();
    const int cabinet =
        addSurface("cabinet", Pattern::kWood, C(0.6f, 0.38f, 0.2f), C(0.36f, 0.2f, 0.1f));
    addBox(cabinet, {-2.72, 1.1, 0.45}, {0.28, 0.6, 0.45});
    newGroup();
    const int table =
        addSurface("table_top", Pattern::kWood, C(0.85f, 0.65f, 0.42f), C(0.6f, 0.42f, 0.25f));
    addBox(table, {1.2, -1.55, 0.735}, {0.6, 0.4, 0.025});
    const int legs =
        addSurface("table_legs", Pattern::kWood, C(0.35f, 0.22f, 0.12f), C(0.25f, 0.15f, 0.08f));
    for (const double sx : {-1.0, 1.0}) {
      for (const double sy : {-1.0, 1.0}) {
        addBox(legs, {1.2 + sx * 0.54, -1.55 + sy * 0.34, 0.355}, {0.03, 0.03, 0.355});
      }
    }
    newGroup();
    const int poster = addSurface("poster", Pattern::kPoster, C(0, 0, 0), C(0.1f, 0.1f, 0.1f));
    addBox(poster, {0.3, -2.49, 1.55}, {0.55, 0.01, 0.4});
    newGroup();
    const int pillar =
        addSurface("pillar", Pattern::kStripes, C(0.85f, 0.3f, 0.25f), C(0.95f, 0.92f, 0.85f));
    Cylinder cylinder;
    cylinder.centre = Eigen::Vector2d(-0.7, 1.9);
    cylinder.radius = 0.22;
    cylinder.z0 = 0.0;
    cylinder.z1 = 1.7;
    cylinder.surface_id = pillar;
    cylinders.push_back(cylinder);
    const Eigen::Vector3d r(cylinder.radius, cylinder.radius, 0.0);
    const Eigen::Vector3d base(cylinder.centre.x(), cylinder.centre.y(), cylinder.z0);
    addToGroup(
        Eigen::AlignedBox3d(base - r, base + r + Eigen::Vector3d(0, 0, cylinder.z1 - cylinder.z0)),
        -1, static_cast<int>(cylinders.size()) - 1);
  }

  // Slab test against a group's bounds; inv_d = 1 / d per axis (inf where d is 0).
  static bool hitsBounds(const Eigen::AlignedBox3d& b, const Eigen::Vector3d& o,
                         const Eigen::Vector3d& inv_d, double t_max) {
    double t0 = internal::kMinRayT, t1 = t_max;
    for (int k = 0; k < 3; ++k) {
      double a = (b.min()[k] - o[k]) * inv_d[k];
      double c = (b.max()[k] - o[k]) * inv_d[k];
      if (a > c) std::swap(a, c);
      t0 = std::max(t0, a);
      t1 = std::min(t1, c);
    }
    return t0 <= t1;
  }

  static int roomFaceId(int axis, bool max_side) {
    if (axis == 2) return max_side ? 1 : 0;
    return 2 + 2 * axis + (max_side ? 1 : 0);
  }

  void roomFaceHit(int axis, bool max_side, double t, const Eigen::Vector3d& p,
                   PrimitiveHit* hit) const {
    hit->t = t;
    hit->normal = Eigen::Vector3d::Zero();
    hit->normal[axis] = max_side ? -1.0 : 1.0;  // into the room
    hit->surface_id = roomFaceId(axis, max_side);
    if (axis == 2) {
      hit->uv = p.head<2>();
    } else {
      hit->uv = Eigen::Vector2d(p[1 - axis], p.z());
    }
  }

  // The room's inner faces (walls are seen from either side).
  bool intersectRoom(const Eigen::Vector3d& o, const Eigen::Vector3d& d, PrimitiveHit* hit) const {
    const Eigen::Vector3d lo = room.min(), hi = room.max();
    const bool inside = (o.array() > lo.array()).all() && (o.array() < hi.array()).all();
    if (inside) {
      // The exit of a convex box is the nearest of the three facing planes.
      double best = std::numeric_limits<double>::infinity();
      int best_axis = -1;
      for (int k = 0; k < 3; ++k) {
        if (d[k] == 0.0) continue;
        const double t = ((d[k] > 0 ? hi[k] : lo[k]) - o[k]) / d[k];
        if (t < best) {
          best = t;
          best_axis = k;
        }
      }
      if (best_axis < 0) return false;
      roomFaceHit(best_axis, d[best_axis] > 0, best, o + best * d, hit);
      return true;
    }
    bool found = false;
    for (int k = 0; k < 3; ++k) {
      if (d[k] == 0.0) continue;
      for (const bool max_side : {false, true}) {
        const double t = ((max_side ? hi[k] : lo[k]) - o[k]) / d[k];
        if (t <= internal::kMinRayT || t >= hit->t) continue;
        const Eigen::Vector3d p = o + t * d;
        bool within = true;
        for (int j = 0; j < 3; ++j) {
          if (j != k && (p[j] < lo[j] - 1e-9 || p[j] > hi[j] + 1e-9)) within = false;
        }
        if (!within) continue;
        roomFaceHit(k, max_side, t, p, hit);
        found = true;
      }
    }
    return found;
  }

  bool intersect(const Eigen::Vector3d& o, const Eigen::Vector3d& d, PrimitiveHit* hit) const {
    hit->t = std::numeric_limits<double>::infinity();
    bool found = intersectRoom(o, d, hit);
    const Eigen::Vector3d inv_d = d.cwiseInverse();
    for (const Group& g : groups) {
      if (!hitsBounds(g.bounds, o, inv_d, hit->t)) continue;
      for (const int i : g.boxes) found = boxes[i].intersect(o, d, hit->t, hit) || found;
      for (const int i : g.cylinders) found = cylinders[i].intersect(o, d, hit->t, hit) || found;
    }
    return found;
  }

  // Light and points are both inside the convex room, so only objects can cast shadows.
  // The light is above every object, so points above them are lit.
  bool inShadow(const Eigen::Vector3d& o, const Eigen::Vector3d& to_light) const {
    if (o.z() >= objects_top_m) return false;
    const Eigen::Vector3d inv_d = to_light.cwiseInverse();
    PrimitiveHit scratch;
    for (const Group& g : groups) {
      if (!hitsBounds(g.bounds, o, inv_d, 1.0)) continue;
      for (const int i : g.boxes) {
        if (boxes[i].occludes(o, to_light, 1.0)) return true;
      }
      for (const int i : g.cylinders) {
        if (cylinders[i].intersect(o, to_light, 1.0, &scratch)) return true;
      }
    }
    return false;
  }

  bool isFree(const Eigen::Vector3d& p) const {
    if (!((p.array() > room.min().array()).all() && (p.array() < room.max().array()).all())) {
      return false;
    }
    for (const Box& box : boxes) {
      if (box.contains(p)) return false;
    }
    for (const Cylinder& c : cylinders) {
      if (c.contains(p)) return false;
    }
    return true;
  }
};

SimScene::SimScene() : SimScene(Config()) {}

SimScene::SimScene(const Config& config) {
  const std::string error = config.validate();
  if (!error.empty()) throw Error(error);
  impl_ = std::make_shared<const Impl>(config);
}

std::optional<SimHit> SimScene::raycast(const Eigen::Vector3d& origin_W,
                                        const Eigen::Vector3d& direction_W) const {
  const double length = direction_W.norm();
  if (!(length > 0.0) || !std::isfinite(length)) return std::nullopt;
  PrimitiveHit hit;
  if (!impl_->intersect(origin_W, direction_W, &hit)) return std::nullopt;
  SimHit out;
  out.distance_m = hit.t * length;
  out.surface_id = hit.surface_id;
  out.point_W = origin_W + hit.t * direction_W;
  out.normal_W = hit.normal;
  out.uv_m = hit.uv;
  return out;
}

Eigen::Vector3f SimScene::shade(const SimHit& hit, double footprint_m) const {
  const Impl& s = *impl_;
  const Eigen::Vector3f albedo = internal::albedo(s.surfaces.at(hit.surface_id).material,
                                                  hit.uv_m.x(), hit.uv_m.y(), footprint_m);
  const Eigen::Vector3d to_light = s.light_W - hit.point_W;
  const double distance = to_light.norm();
  const double cosine = hit.normal_W.dot(to_light) / distance;
  double light = Impl::kAmbient;
  if (cosine > 0.0 &&
      !(s.config.shadows && s.inShadow(hit.point_W + 1e-6 * hit.normal_W, to_light))) {
    light += Impl::kDiffuse * cosine / (1.0 + Impl::kFalloff * distance * distance);
  }
  return (albedo * static_cast<float>(light)).cwiseMin(1.0f);
}

Eigen::AlignedBox3d SimScene::bounds() const { return impl_->room; }

bool SimScene::isFree(const Eigen::Vector3d& point_W) const { return impl_->isFree(point_W); }

int SimScene::surfaceCount() const { return static_cast<int>(impl_->surfaces.size()); }

const std::string& SimScene::surfaceName(int surface_id) const {
  if (surface_id < 0 || surface_id >= surfaceCount()) {
    throw Error("sim surface id " + std::to_string(surface_id) + " out of range [0, " +
                std::to_string(surfaceCount()) + ")");
  }
  return impl_->surfaces[surface_id].name;
}

int SimScene::surfaceId(const std::string& name) const {
  std::ostringstream names;
  for (int i = 0; i < surfaceCount(); ++i) {
    if (impl_->surfaces[i].name == name) return i;
    names << (i ? ", " : "") << impl_->surfaces[i].name;
  }
  throw Error("unknown sim surface '" + name + "' (valid: " + names.str() + ")");
}

Eigen::Vector3d SimScene::lightPosition() const { return impl_->light_W; }

std::vector<SurfacePoint> SimScene::sampleSurfacePoints(double spacing_m) const {
  if (!(spacing_m >= 0.005 && spacing_m <= 1.0)) {
    std::ostringstream msg;
    msg << "sim surface sampling: expected a spacing in [0.005, 1] m, got " << spacing_m;
    throw Error(msg.str());
  }
  const Impl& s = *impl_;
  std::vector<SurfacePoint> points;
  // A candidate is kept when the space just in front of it is free and a ray shot back at it
  // from there lands on it (so points buried under or inside other solids are dropped).
  auto consider = [&](const Eigen::Vector3d& p, const Eigen::Vector3d& n, int surface_id) {
    constexpr double kProbe = 0.01;
    if (!s.isFree(p + 1e-3 * n)) return;
    const auto hit = raycast(p + kProbe * n, -n);
    if (!hit || hit->surface_id != surface_id || std::abs(hit->distance_m - kProbe) > 1e-6) {
      return;
    }
    points.push_back({hit->point_W, hit->normal_W, shade(*hit, spacing_m), surface_id});
  };
  // Calls f(a, b) on a centred grid over [0, len_a] x [0, len_b] with steps <= spacing_m.
  auto grid = [&](double len_a, double len_b, const auto& f) {
    const int na = std::max(1, static_cast<int>(std::ceil(len_a / spacing_m - 1e-9)));
    const int nb = std::max(1, static_cast<int>(std::ceil(len_b / spacing_m - 1e-9)));
    for (int i = 0; i < na; ++i) {
      for (int j = 0; j < nb; ++j) f((i + 0.5) * len_a / na, (j + 0.5) * len_b / nb);
    }
  };

  const Eigen::Vector3d lo = s.room.min(), size = s.room.sizes();
  for (int axis = 0; axis < 3; ++axis) {
    const int a = axis == 0 ? 1 : 0;
    const int b = axis == 2 ? 1 : 2;
    for (const bool max_side : {false, true}) {
      Eigen::Vector3d n = Eigen::Vector3d::Zero();
      n[axis] = max_side ? -1.0 : 1.0;
      grid(size[a], size[b], [&](double da, double db) {
        Eigen::Vector3d p = lo;
        p[axis] = max_side ? s.room.max()[axis] : lo[axis];
        p[a] += da;
        p[b] += db;
        consider(p, n, Impl::roomFaceId(axis, max_side));
      });
    }
  }
  for (const Box& box : s.boxes) {
    for (int axis = 0; axis < 3; ++axis) {
      const int a = axis == 0 ? 1 : 0;
      const int b = axis == 2 ? 1 : 2;
      for (const double side : {-1.0, 1.0}) {
        Eigen::Vector3d n_L = Eigen::Vector3d::Zero();
        n_L[axis] = side;
        grid(2 * box.half[a], 2 * box.half[b], [&](double da, double db) {
          Eigen::Vector3d p_L = -box.half;
          p_L[axis] = side * box.half[axis];
          p_L[a] += da;
          p_L[b] += db;
          consider(box.centre + box.toWorld(p_L), box.toWorld(n_L), box.surface_id);
        });
      }
    }
  }
  for (const Cylinder& c : s.cylinders) {
    const double circumference = 2.0 * 3.14159265358979 * c.radius;
    grid(circumference, c.z1 - c.z0, [&](double arc, double dz) {
      const double angle = arc / c.radius;
      const Eigen::Vector3d n(std::cos(angle), std::sin(angle), 0.0);
      const Eigen::Vector3d p(c.centre.x() + c.radius * n.x(), c.centre.y() + c.radius * n.y(),
                              c.z0 + dz);
      consider(p, n, c.surface_id);
    });
    for (const double z : {c.z0, c.z1}) {
      grid(2 * c.radius, 2 * c.radius, [&](double dx, double dy) {
        const Eigen::Vector2d q(dx - c.radius, dy - c.radius);
        if (q.norm() >= c.radius) return;
        consider(Eigen::Vector3d(c.centre.x() + q.x(), c.centre.y() + q.y(), z),
                 Eigen::Vector3d(0.0, 0.0, z == c.z1 ? 1.0 : -1.0), c.surface_id);
      });
    }
  }
  return points;
}

}  // namespace carve::sim
