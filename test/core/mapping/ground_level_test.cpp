#include "carve_ros/core/mapping/ground_level.h"

#include <memory>

#include <gtest/gtest.h>

#include "carve_ros/core/mapping/octomap_integrator.h"
#include "carve_ros/core/mapping/projected_map.h"
#include "synthetic_room.h"

namespace carve::mapping {
namespace {

using test::SyntheticRoom;

// The synthetic room moved down by 1.3 m, as in a gravity-aligned CARVE map whose origin is the
// first camera: the floor is at z = -1.29 and nothing says so but the map itself.
constexpr double kDrop = 1.3;

SyntheticRoom loweredRoom() {
  SyntheticRoom room;
  room.floor_z -= kDrop;
  room.ceiling_z -= kDrop;
  return room;
}

std::unique_ptr<OctomapIntegrator> roomMap(const SyntheticRoom& room) {
  auto map = std::make_unique<OctomapIntegrator>(OctomapIntegrator::Config{});
  for (Eigen::Isometry3d pose : SyntheticRoom::poses()) {
    pose.translation().z() -= kDrop;
    map->integrate(room.render(pose).transformed(pose), pose.translation());
  }
  return map;
}

TEST(GroundLevel, IsTheFloorNotTheCeilingNorStrayPointsBelow) {
  const SyntheticRoom room = loweredRoom();
  auto map = roomMap(room);
  // A few stray points under the floor (depth noise) must not become the ground.
  PointCloud stray;
  for (int i = 0; i < 10; ++i) stray.points.emplace_back(0.1f * i, 0.2f, -1.62f);
  map->integrate(stray, Eigen::Vector3d(0, 0, 0));
  const auto ground = estimateGroundLevel(map->tree());
  ASSERT_TRUE(ground.has_value());
  EXPECT_NEAR(*ground, room.floor_z, 0.05);  // within one voxel
}

TEST(GroundLevel, EmptyMapHasNone) {
  OctomapIntegrator map(OctomapIntegrator::Config{});
  EXPECT_FALSE(estimateGroundLevel(map.tree()).has_value());
  // Stray points alone are not a floor either.
  PointCloud stray;
  for (int i = 0; i < 10; ++i) stray.points.emplace_back(0.1f * i, 0.2f, -1.6f);
  map.integrate(stray, Eigen::Vector3d::Zero());
  EXPECT_FALSE(estimateGroundLevel(map.tree()).has_value());
}

TEST(GroundLevel, HeightBandAboveTheGroundMakesTheFloorFreeAndWallsOccupied) {
  const SyntheticRoom room = loweredRoom();
  const auto map = roomMap(room);
  ProjectionConfig config;  // no absolute band: only the ground decides
  config.ground_z_m = estimateGroundLevel(map->tree());
  ASSERT_TRUE(config.ground_z_m.has_value());
  EXPECT_NEAR(config.minZ(), *config.ground_z_m + 0.1, 1e-12);
  EXPECT_NEAR(config.maxZ(), *config.ground_z_m + 2.0, 1e-12);
  const OccupancyGrid2D grid = projectMap(map->tree(), config);
  EXPECT_EQ(grid.valueAt(0.02, 0.02), OccupancyGrid2D::kFree);
  EXPECT_EQ(grid.valueAt(1.0, 0.5), OccupancyGrid2D::kFree);
  EXPECT_EQ(grid.valueAt(2.02, 0.1), OccupancyGrid2D::kOccupied);
  EXPECT_EQ(grid.valueAt(0.3, 1.52), OccupancyGrid2D::kOccupied);
  // Without a ground level the same map projects its floor as an obstacle.
  EXPECT_EQ(projectMap(map->tree()).valueAt(1.0, 0.5), OccupancyGrid2D::kOccupied);
  // octomap_server's absolute band still applies on top of the ground band.
  config.occupancy_max_z_m = -1.25;
  EXPECT_NEAR(config.maxZ(), -1.25, 1e-12);
}

}  // namespace
}  // namespace carve::mapping
