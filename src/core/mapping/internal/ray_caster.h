#pragma once

#include <cmath>
#include <cstdint>
#include <limits>
#include <vector>  // before OcTreeKey.h, which uses std::vector without it

#include <octomap/OcTreeKey.h>
#include <octomap/octomap_types.h>

namespace carve::mapping::internal {

// 3D-DDA voxel traversal (Amanatides & Woo) over a 16-level octree grid. It uses the same
// float/double arithmetic as OcTreeBaseImpl::computeRayKeys, so for the same origin and end it
// yields the same voxels (the end voxel excluded), without writing into a KeyRay.
class RayCaster {
 public:
  static constexpr int kTreeMaxVal = 32768;  // octomap tree_max_val for 16 levels

  explicit RayCaster(double resolution_m)
      : resolution_(resolution_m), resolution_factor_(1.0 / resolution_m) {}

  double resolution() const { return resolution_; }

  bool coordToKeyChecked(double coordinate, octomap::key_type* key) const {
    const int scaled = static_cast<int>(std::floor(resolution_factor_ * coordinate)) + kTreeMaxVal;
    if (scaled >= 0 && static_cast<unsigned>(scaled) < 2u * kTreeMaxVal) {
      *key = static_cast<octomap::key_type>(scaled);
      return true;
    }
    return false;
  }

  bool coordToKeyChecked(const octomap::point3d& p, octomap::OcTreeKey* key) const {
    return coordToKeyChecked(p(0), &(*key)[0]) && coordToKeyChecked(p(1), &(*key)[1]) &&
           coordToKeyChecked(p(2), &(*key)[2]);
  }

  double keyToCoord(octomap::key_type key) const {
    return (static_cast<double>(static_cast<int>(key) - kTreeMaxVal) + 0.5) * resolution_;
  }

  octomap::point3d keyToCoord(const octomap::OcTreeKey& key) const {
    return octomap::point3d(static_cast<float>(keyToCoord(key[0])),
                            static_cast<float>(keyToCoord(key[1])),
                            static_cast<float>(keyToCoord(key[2])));
  }

  // Calls visit(key) for every voxel the segment origin -> end crosses, the origin's voxel
  // included and the end's excluded. False (and no call) when either point is off the grid.
  template <typename Visit>
  bool castRay(const octomap::point3d& origin, const octomap::point3d& end, Visit&& visit) const {
    octomap::OcTreeKey key_origin, key_end;
    if (!coordToKeyChecked(origin, &key_origin) || !coordToKeyChecked(end, &key_end)) {
      return false;
    }
    if (key_origin == key_end) return true;
    visit(key_origin);

    octomap::point3d direction = end - origin;
    const float length = static_cast<float>(direction.norm());
    direction /= length;

    // Per-axis state in named scalars (registers) and a branch-free choice of the axis to
    // step: the choice is data dependent and mispredicts half the time as a branch. The tie
    // rules and the double arithmetic are those of computeRayKeys.
    int step[3];
    double t_max[3];
    double t_delta[3];
    for (unsigned i = 0; i < 3; ++i) {
      if (direction(i) > 0.0) {
        step[i] = 1;
      } else if (direction(i) < 0.0) {
        step[i] = -1;
      } else {
        step[i] = 0;
      }
      if (step[i] != 0) {
        double border = keyToCoord(key_origin[i]);
        border += static_cast<float>(step[i] * resolution_ * 0.5);
        t_max[i] = (border - origin(i)) / direction(i);
        t_delta[i] = resolution_ / std::fabs(direction(i));
      } else {
        t_max[i] = std::numeric_limits<double>::max();
        t_delta[i] = std::numeric_limits<double>::max();
      }
    }
    double t0 = t_max[0], t1 = t_max[1], t2 = t_max[2];
    const double d0 = t_delta[0], d1 = t_delta[1], d2 = t_delta[2];
    const int s0 = step[0], s1 = step[1], s2 = step[2];
    int k0 = key_origin[0], k1 = key_origin[1], k2 = key_origin[2];
    const int e0 = key_end[0], e1 = key_end[1], e2 = key_end[2];
    const double len = length;
    while (true) {
      const bool c01 = t0 < t1;
      const bool pick0 = c01 & (t0 < t2);
      const bool pick1 = !c01 & (t1 < t2);
      const bool pick2 = !(pick0 | pick1);
      k0 += pick0 ? s0 : 0;
      k1 += pick1 ? s1 : 0;
      k2 += pick2 ? s2 : 0;
      t0 = pick0 ? t0 + d0 : t0;
      t1 = pick1 ? t1 + d1 : t1;
      t2 = pick2 ? t2 + d2 : t2;
      if (k0 == e0 && k1 == e1 && k2 == e2) break;
      // Rounding can step past the end voxel's neighbour without entering it: stop at the length.
      const double travelled = std::min(std::min(t0, t1), t2);
      if (travelled > len) break;
      visit(octomap::OcTreeKey(static_cast<octomap::key_type>(k0),
                               static_cast<octomap::key_type>(k1),
                               static_cast<octomap::key_type>(k2)));
    }
    return true;
  }

 private:
  double resolution_;
  double resolution_factor_;
};

}  // namespace carve::mapping::internal
