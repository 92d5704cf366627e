#include "carve_ros/core/mapping/projected_map.h"

#include <gtest/gtest.h>

#include "carve_ros/core/mapping/occupied_voxels.h"
#include "carve_ros/core/mapping/octomap_integrator.h"
#include "synthetic_room.h"

namespace carve::mapping {
namespace {

using test::SyntheticRoom;

void integrateRoom(OctomapIntegrator* map, std::size_t first = 0, std::size_t last = 4) {
  SyntheticRoom room;
  const auto poses = SyntheticRoom::poses();
  for (std::size_t i = first; i < last; ++i) {
    map->integrate(room.render(poses[i]).transformed(poses[i]), poses[i].translation());
  }
}

TEST(ProjectedMap, FloorIsFreeAndWallsAreOccupied) {
  OctomapIntegrator map(OctomapIntegrator::Config{});
  integrateRoom(&map);
  ProjectionConfig config;
  config.occupancy_min_z_m = 0.1;  // above the floor
  config.occupancy_max_z_m = 2.0;
  const OccupancyGrid2D grid = projectMap(map.tree(), config);
  ASSERT_FALSE(grid.empty());
  EXPECT_DOUBLE_EQ(grid.resolution_m, 0.05);
  EXPECT_EQ(grid.data.size(), static_cast<std::size_t>(grid.width) * grid.height);
  // The room's floor area (seen through free space above it) is free.
  EXPECT_EQ(grid.valueAt(0.02, 0.02), OccupancyGrid2D::kFree);
  EXPECT_EQ(grid.valueAt(1.0, 0.5), OccupancyGrid2D::kFree);
  // Walls seen by the cameras are occupied.
  EXPECT_EQ(grid.valueAt(2.02, 0.1), OccupancyGrid2D::kOccupied);
  EXPECT_EQ(grid.valueAt(-2.02, 0.3), OccupancyGrid2D::kOccupied);
  EXPECT_EQ(grid.valueAt(0.3, 1.52), OccupancyGrid2D::kOccupied);
  // Beyond the walls nothing is known.
  EXPECT_EQ(grid.valueAt(5.0, 5.0), OccupancyGrid2D::kUnknown);
  std::size_t free = 0, occupied = 0;
  for (std::int8_t v : grid.data) {
    free += v == OccupancyGrid2D::kFree;
    occupied += v == OccupancyGrid2D::kOccupied;
  }
  EXPECT_GT(free, 4 * occupied / 2);

  // Without the z band the floor itself projects as occupied.
  const OccupancyGrid2D all = projectMap(map.tree());
  EXPECT_EQ(all.valueAt(1.0, 0.5), OccupancyGrid2D::kOccupied);
}

TEST(ProjectedMap, IncrementalUpdateEqualsFullProjection) {
  OctomapIntegrator map(OctomapIntegrator::Config{});
  integrateRoom(&map, 0, 2);
  ProjectionConfig config;
  config.occupancy_min_z_m = 0.1;
  config.occupancy_max_z_m = 2.0;
  OccupancyGrid2D grid = projectMap(map.tree(), config);
  map.takeChanges();
  // A small change inside the grid: a local update.
  PointCloud cloud;
  cloud.points = {Eigen::Vector3f(0.52f, 0.27f, 0.52f)};
  map.integrate(cloud, Eigen::Vector3d(0.1, 0.1, 1.0));
  EXPECT_TRUE(updateProjectedMap(map.tree(), config, map.takeChanges(), &grid));
  OccupancyGrid2D full = projectMap(map.tree(), config);
  EXPECT_EQ(grid.data, full.data);
  EXPECT_EQ(grid.valueAt(0.52, 0.27), OccupancyGrid2D::kOccupied);
  // More scans reach outside the grid: recomputed, still equal.
  integrateRoom(&map, 2, 4);
  updateProjectedMap(map.tree(), config, map.takeChanges(), &grid);
  full = projectMap(map.tree(), config);
  EXPECT_EQ(grid.width, full.width);
  EXPECT_EQ(grid.data, full.data);
}

TEST(OccupiedVoxels, GroupsOccupiedLeavesByDepth) {
  OctomapIntegrator map(OctomapIntegrator::Config{});
  integrateRoom(&map);
  const OccupiedVoxels voxels = collectOccupiedVoxels(map.tree());
  ASSERT_EQ(voxels.levels.size(), 17u);
  EXPECT_DOUBLE_EQ(voxels.levels[16].size_m, 0.05);
  EXPECT_DOUBLE_EQ(voxels.levels[15].size_m, 0.1);
  EXPECT_EQ(voxels.size(), map.stats().occupied_voxels);  // unpruned: all at depth 16
  EXPECT_EQ(voxels.allCenters().size(), voxels.size());
  for (const auto& c : voxels.levels[16].centers_W) {
    // Centres sit on the room's walls, floor or ceiling.
    const bool on_wall = std::abs(std::abs(c.x()) - 2.025f) < 0.03f ||
                         std::abs(std::abs(c.y()) - 1.525f) < 0.03f ||
                         std::abs(c.z() - 0.025f) < 0.03f || std::abs(c.z() - 2.525f) < 0.03f;
    ASSERT_TRUE(on_wall) << c.transpose();
  }
  OccupiedVoxelsOptions band;
  band.min_z_m = 0.1;
  band.max_z_m = 2.0;
  const OccupiedVoxels walls = collectOccupiedVoxels(map.tree(), band);
  EXPECT_LT(walls.size(), voxels.size());
  for (const auto& c : walls.allCenters()) {
    EXPECT_GT(c.z(), 0.1f);
    EXPECT_LT(c.z(), 2.0f);
  }
}

}  // namespace
}  // namespace carve::mapping
