#pragma once

#include <algorithm>
#include <cmath>
#include <limits>

#include <Eigen/Core>

namespace carve::sim::internal {

// Ray parameters at or below this (in units of the direction's length) count as the origin.
constexpr double kMinRayT = 1e-7;

// What an intersection routine reports: the ray parameter t (hit = o + t d, t in units of
// |d|), the surface normal, texture coordinates and the surface it belongs to.
struct PrimitiveHit {
  double t = std::numeric_limits<double>::infinity();
  Eigen::Vector3d normal = Eigen::Vector3d::Zero();
  Eigen::Vector2d uv = Eigen::Vector2d::Zero();
  int surface_id = -1;
};

// A box turned by yaw about the world z axis (yaw 0 = axis-aligned).
struct Box {
  Eigen::Vector3d centre = Eigen::Vector3d::Zero();
  Eigen::Vector3d half = Eigen::Vector3d::Constant(0.5);
  double cos_yaw = 1.0;
  double sin_yaw = 0.0;
  int surface_id = -1;

  Eigen::Vector3d toLocal(const Eigen::Vector3d& v_W) const {
    return Eigen::Vector3d(cos_yaw * v_W.x() + sin_yaw * v_W.y(),
                           -sin_yaw * v_W.x() + cos_yaw * v_W.y(), v_W.z());
  }
  Eigen::Vector3d toWorld(const Eigen::Vector3d& v_L) const {
    return Eigen::Vector3d(cos_yaw * v_L.x() - sin_yaw * v_L.y(),
                           sin_yaw * v_L.x() + cos_yaw * v_L.y(), v_L.z());
  }
  bool contains(const Eigen::Vector3d& p_W) const {
    const Eigen::Vector3d p = toLocal(p_W - centre);
    return std::abs(p.x()) < half.x() && std::abs(p.y()) < half.y() && std::abs(p.z()) < half.z();
  }

  // Slab test in the box frame; a ray starting inside reports the face it leaves through.
  bool intersect(const Eigen::Vector3d& o_W, const Eigen::Vector3d& d_W, double t_max,
                 PrimitiveHit* hit) const {
    const Eigen::Vector3d o = toLocal(o_W - centre);
    const Eigen::Vector3d d = toLocal(d_W);
    double t_near = -std::numeric_limits<double>::infinity();
    double t_far = std::numeric_limits<double>::infinity();
    int axis_near = -1, axis_far = -1;
    for (int k = 0; k < 3; ++k) {
      if (std::abs(d[k]) < 1e-15) {
        if (std::abs(o[k]) > half[k]) return false;
        continue;
      }
      const double inv = 1.0 / d[k];
      double t0 = (-half[k] - o[k]) * inv;
      double t1 = (half[k] - o[k]) * inv;
      if (t0 > t1) std::swap(t0, t1);
      if (t0 > t_near) {
        t_near = t0;
        axis_near = k;
      }
      if (t1 < t_far) {
        t_far = t1;
        axis_far = k;
      }
      if (t_near > t_far) return false;
    }
    double t;
    int axis;
    double side;  // +1 = the face on the positive side of the axis
    if (t_near > kMinRayT) {
      t = t_near;
      axis = axis_near;
      side = d[axis] > 0 ? -1.0 : 1.0;
    } else if (t_far > kMinRayT) {
      t = t_far;
      axis = axis_far;
      side = d[axis] > 0 ? 1.0 : -1.0;
    } else {
      return false;
    }
    if (t >= t_max || axis < 0) return false;
    const Eigen::Vector3d p = o + t * d + half;  // from the box's minimum corner
    Eigen::Vector3d n_L = Eigen::Vector3d::Zero();
    n_L[axis] = side;
    const int face = 2 * axis + (side > 0 ? 1 : 0);
    hit->t = t;
    hit->normal = toWorld(n_L);
    const int a = axis == 0 ? 1 : 0;
    const int b = axis == 2 ? 1 : 2;
    hit->uv = Eigen::Vector2d(p[a] + 1.7 * face, p[b]);  // offset so faces differ
    hit->surface_id = surface_id;
    return true;
  }

  // Any hit with kMinRayT < t < t_max (for shadow rays).
  bool occludes(const Eigen::Vector3d& o_W, const Eigen::Vector3d& d_W, double t_max) const {
    const Eigen::Vector3d o = toLocal(o_W - centre);
    const Eigen::Vector3d d = toLocal(d_W);
    double t_near = kMinRayT, t_far = t_max;
    for (int k = 0; k < 3; ++k) {
      if (std::abs(d[k]) < 1e-15) {
        if (std::abs(o[k]) > half[k]) return false;
        continue;
      }
      const double inv = 1.0 / d[k];
      double t0 = (-half[k] - o[k]) * inv;
      double t1 = (half[k] - o[k]) * inv;
      if (t0 > t1) std::swap(t0, t1);
      t_near = std::max(t_near, t0);
      t_far = std::min(t_far, t1);
      if (t_near > t_far) return false;
    }
    return true;
  }
};

// A vertical cylinder with caps, z0 <= z <= z1.
struct Cylinder {
  Eigen::Vector2d centre = Eigen::Vector2d::Zero();
  double radius = 0.5;
  double z0 = 0.0;
  double z1 = 1.0;
  int surface_id = -1;

  bool contains(const Eigen::Vector3d& p) const {
    return p.z() > z0 && p.z() < z1 && (p.head<2>() - centre).squaredNorm() < radius * radius;
  }

  bool intersect(const Eigen::Vector3d& o, const Eigen::Vector3d& d, double t_max,
                 PrimitiveHit* hit) const {
    bool found = false;
    const double ox = o.x() - centre.x(), oy = o.y() - centre.y();
    const double a = d.x() * d.x() + d.y() * d.y();
    if (a > 1e-18) {
      const double b = ox * d.x() + oy * d.y();
      const double c = ox * ox + oy * oy - radius * radius;
      const double disc = b * b - a * c;
      if (disc >= 0.0) {
        const double root = std::sqrt(disc);
        for (const double t : {(-b - root) / a, (-b + root) / a}) {
          if (t <= kMinRayT || t >= t_max) continue;
          const double z = o.z() + t * d.z();
          if (z < z0 || z > z1) continue;
          const double px = ox + t * d.x(), py = oy + t * d.y();
          hit->t = t;
          t_max = t;
          hit->normal = Eigen::Vector3d(px, py, 0.0) / radius;
          if (c < 0.0) hit->normal = -hit->normal;  // seen from inside
          hit->uv = Eigen::Vector2d(radius * (std::atan2(py, px) + 3.14159265358979), z);
          hit->surface_id = surface_id;
          found = true;
          break;
        }
      }
    }
    if (std::abs(d.z()) > 1e-15) {
      for (const double zc : {z0, z1}) {
        const double t = (zc - o.z()) / d.z();
        if (t <= kMinRayT || t >= t_max) continue;
        const double px = ox + t * d.x(), py = oy + t * d.y();
        if (px * px + py * py > radius * radius) continue;
        hit->t = t;
        t_max = t;
        const bool top = zc == z1;
        hit->normal = Eigen::Vector3d(0.0, 0.0, top ? 1.0 : -1.0);
        if (o.z() > z0 && o.z() < z1) hit->normal = -hit->normal;  // seen from inside
        hit->uv = Eigen::Vector2d(px + (top ? 10.0 : 20.0), py);
        hit->surface_id = surface_id;
        found = true;
      }
    }
    return found;
  }
};

}  // namespace carve::sim::internal
