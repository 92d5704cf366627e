#pragma once

#include <cmath>
#include <limits>
#include <vector>

#include <octomap/OcTree.h>
#include <Eigen/Geometry>

#include "carve_ros/core/mapping/octomap_integrator.h"
#include "carve_ros/core/mapping/point_cloud.h"

namespace carve::mapping::test {

// A closed box room (floor, ceiling, four walls), rendered exactly by ray-plane intersection.
// Plane offsets sit away from 5 cm voxel borders so no point lands on a border.
struct SyntheticRoom {
  double floor_z = 0.01;
  double ceiling_z = 2.51;
  double half_x = 2.01;  // walls at x = ±half_x
  double half_y = 1.51;  // walls at y = ±half_y

  // Depth along the camera's z of the first wall hit by pixel (u, v), camera T_W_C.
  PointCloud render(const Eigen::Isometry3d& T_W_C, int width = 160, int height = 120,
                    double focal_px = 90.0) const {
    PointCloud cloud_C;
    const Eigen::Vector3d o = T_W_C.translation();
    for (int v = 0; v < height; ++v) {
      for (int u = 0; u < width; ++u) {
        const Eigen::Vector3d ray_C((u - 0.5 * width) / focal_px, (v - 0.5 * height) / focal_px,
                                    1.0);
        const Eigen::Vector3d d = T_W_C.linear() * ray_C;
        double t = std::numeric_limits<double>::infinity();
        auto hit = [&](int axis, double plane) {
          if (std::abs(d[axis]) < 1e-12) return;
          const double s = (plane - o[axis]) / d[axis];
          if (s > 1e-6) t = std::min(t, s);
        };
        hit(0, half_x);
        hit(0, -half_x);
        hit(1, half_y);
        hit(1, -half_y);
        hit(2, floor_z);
        hit(2, ceiling_z);
        if (!std::isfinite(t)) continue;
        cloud_C.points.push_back((ray_C * t).cast<float>());  // z of ray_C is 1: depth = t
      }
    }
    return cloud_C;
  }

  // A camera at `position` looking along `forward` (world), optical axes (x right, y down).
  static Eigen::Isometry3d lookAt(const Eigen::Vector3d& position, const Eigen::Vector3d& forward) {
    const Eigen::Vector3d z = forward.normalized();
    const Eigen::Vector3d x = z.cross(Eigen::Vector3d::UnitZ()).normalized();
    const Eigen::Vector3d y = z.cross(x);
    Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
    T.linear().col(0) = x;
    T.linear().col(1) = y;
    T.linear().col(2) = z;
    T.translation() = position;
    return T;
  }

  // A few poses around the room centre, looking at the walls and down at the floor.
  static std::vector<Eigen::Isometry3d> poses() {
    return {lookAt({0.0, 0.0, 1.2}, {1.0, 0.2, -0.4}), lookAt({0.3, -0.2, 1.3}, {-1.0, 0.3, -0.3}),
            lookAt({-0.2, 0.3, 1.1}, {0.2, 1.0, -0.5}),
            lookAt({0.1, 0.1, 1.4}, {-0.3, -1.0, -0.6})};
  }
};

inline octomap::OcTree makeBaselineTree(const OctomapIntegrator::Config& config) {
  octomap::OcTree tree(config.resolution_m);
  tree.setProbHit(config.prob_hit);
  tree.setProbMiss(config.prob_miss);
  tree.setClampingThresMin(config.clamping_min);
  tree.setClampingThresMax(config.clamping_max);
  tree.setOccupancyThres(config.occupancy_threshold);
  return tree;
}

// OcTree::insertPointCloud as octomap_server calls it (non-lazy, not discretised).
inline void insertBaseline(octomap::OcTree* tree, const PointCloud& points_W,
                           const Eigen::Vector3d& origin_W, double max_range_m) {
  octomap::Pointcloud pc;
  for (const auto& p : points_W.points) pc.push_back(p.x(), p.y(), p.z());
  tree->insertPointCloud(pc, octomap::point3d(origin_W.x(), origin_W.y(), origin_W.z()),
                         max_range_m, false, false);
}

}  // namespace carve::mapping::test
