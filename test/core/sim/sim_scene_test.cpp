#include "carve_ros/core/sim/sim_scene.h"

#include <cmath>
#include <map>

#include <gtest/gtest.h>

#include "carve_ros/core/common/error.h"

namespace carve::sim {
namespace {

TEST(SimScene, RoomIsSixByFiveByTwoPointEight) {
  const SimScene scene;
  const Eigen::AlignedBox3d room = scene.bounds();
  EXPECT_TRUE(room.min().isApprox(Eigen::Vector3d(-3.0, -2.5, 0.0)));
  EXPECT_TRUE(room.max().isApprox(Eigen::Vector3d(3.0, 2.5, 2.8)));
  EXPECT_TRUE(room.contains(scene.lightPosition()));
  EXPECT_TRUE(scene.isFree(scene.lightPosition()));
}

TEST(SimScene, RaycastHitsKnownWallsAtAnalyticDistances) {
  const SimScene scene;
  const Eigen::Vector3d o(2.0, 0.0, 1.4);  // clear of the poster and the furniture
  const struct {
    Eigen::Vector3d direction;
    const char* surface;
    double distance_m;
  } cases[] = {
      {{1, 0, 0}, "wall_x_max", 1.0},
      {{-1, 0, 0}, "wall_x_min", 5.0},
      {{0, 1, 0}, "wall_y_max", 2.5},
      {{0, -1, 0}, "wall_y_min", 2.5},
      {{0, 0, 1}, "ceiling", 1.4},
      {{0, 0, -1}, "floor", 1.4},
      {{1, 0, 1.4}, "wall_x_max", std::hypot(1.0, 1.4)},  // the top corner edge
      {{0, 0, -0.25}, "floor", 1.4},                      // direction need not be unit
  };
  for (const auto& c : cases) {
    const auto hit = scene.raycast(o, c.direction);
    ASSERT_TRUE(hit.has_value()) << c.surface;
    EXPECT_NEAR(hit->distance_m, c.distance_m, 1e-9) << c.surface;
    if (std::string(c.surface) != "wall_x_max" || c.direction.z() == 0.0) {
      EXPECT_EQ(scene.surfaceName(hit->surface_id), c.surface);
    }
    EXPECT_TRUE(hit->point_W.isApprox(o + c.distance_m * c.direction.normalized(), 1e-9));
    // Room normals point into the room, i.e. back against the ray.
    EXPECT_LT(hit->normal_W.dot(c.direction), 0.0);
    EXPECT_NEAR(hit->normal_W.norm(), 1.0, 1e-12);
  }
}

TEST(SimScene, RaycastHitsObjects) {
  const SimScene scene;
  // Straight down onto the crate's top (0.6 m high) and the table top (0.76 m).
  auto crate = scene.raycast({2.4, 1.35, 2.0}, {0, 0, -1});
  ASSERT_TRUE(crate);
  EXPECT_EQ(scene.surfaceName(crate->surface_id), "crate");
  EXPECT_NEAR(crate->distance_m, 1.4, 1e-9);
  EXPECT_TRUE(crate->normal_W.isApprox(Eigen::Vector3d::UnitZ()));
  auto table = scene.raycast({1.2, -1.55, 2.0}, {0, 0, -1});
  ASSERT_TRUE(table);
  EXPECT_EQ(scene.surfaceName(table->surface_id), "table_top");
  EXPECT_NEAR(table->distance_m, 2.0 - 0.76, 1e-9);
  // Horizontally into the pillar (radius 0.22 at (-0.7, 1.9)).
  auto pillar = scene.raycast({-0.7, 0.0, 1.0}, {0, 1, 0});
  ASSERT_TRUE(pillar);
  EXPECT_EQ(scene.surfaceName(pillar->surface_id), "pillar");
  EXPECT_NEAR(pillar->distance_m, 1.9 - 0.22, 1e-9);
  EXPECT_TRUE(pillar->normal_W.isApprox(-Eigen::Vector3d::UnitY()));
  // The rotated tall box: its centre column is hit from above at its top, 1.2 m.
  auto tall = scene.raycast({-2.0, -1.55, 2.5}, {0, 0, -1});
  ASSERT_TRUE(tall);
  EXPECT_EQ(scene.surfaceName(tall->surface_id), "tall_box");
  EXPECT_NEAR(tall->distance_m, 1.3, 1e-9);
}

TEST(SimScene, RaycastFromOutsideHitsTheOuterWall) {
  const SimScene scene;
  const auto hit = scene.raycast({10.0, 0.0, 1.0}, {-1, 0, 0});
  ASSERT_TRUE(hit);
  EXPECT_EQ(scene.surfaceName(hit->surface_id), "wall_x_max");
  EXPECT_NEAR(hit->distance_m, 7.0, 1e-9);
  EXPECT_FALSE(scene.raycast({10.0, 0.0, 1.0}, {1, 0, 0}));  // away from the room
  EXPECT_FALSE(scene.raycast({0.0, 0.0, 1.0}, {0, 0, 0}));   // no direction
}

TEST(SimScene, NamesAndIds) {
  const SimScene scene;
  EXPECT_GE(scene.surfaceCount(), 12);
  for (int id = 0; id < scene.surfaceCount(); ++id) {
    EXPECT_EQ(scene.surfaceId(scene.surfaceName(id)), id);
  }
  EXPECT_THROW(scene.surfaceName(-1), Error);
  EXPECT_THROW(scene.surfaceName(scene.surfaceCount()), Error);
  try {
    scene.surfaceId("sofa");
    FAIL() << "expected carve::Error";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("floor"), std::string::npos) << e.what();
  }
}

TEST(SimScene, FreeSpace) {
  const SimScene scene;
  EXPECT_TRUE(scene.isFree({0.0, 0.0, 1.4}));
  EXPECT_FALSE(scene.isFree({2.1, 1.6, 0.3}));   // inside the crate
  EXPECT_FALSE(scene.isFree({-0.7, 1.9, 1.0}));  // inside the pillar
  EXPECT_FALSE(scene.isFree({0.0, 0.0, 3.0}));   // above the ceiling
  EXPECT_FALSE(scene.isFree({4.0, 0.0, 1.0}));   // outside the room
}

TEST(SimScene, ShadingIsViewIndependentAndLit) {
  const SimScene scene;
  // The same floor point seen along two different rays has the same colour.
  const Eigen::Vector3d p(0.3, -0.4, 0.0);
  const Eigen::Vector3d a(-1.0, 0.5, 1.4), b(1.5, 1.0, 1.2);
  const auto hit_a = scene.raycast(a, p - a), hit_b = scene.raycast(b, p - b);
  ASSERT_TRUE(hit_a && hit_b);
  ASSERT_TRUE(hit_a->point_W.isApprox(hit_b->point_W, 1e-9));
  const Eigen::Vector3f ca = scene.shade(*hit_a, 0.004), cb = scene.shade(*hit_b, 0.004);
  EXPECT_LT((ca - cb).cwiseAbs().maxCoeff(), 1e-5f);
  EXPECT_GT(ca.maxCoeff(), 0.05f);
  EXPECT_LE(ca.maxCoeff(), 1.0f);
  // A point beside the crate, on its side away from the light, lies in its shadow.
  SimScene::Config unlit;
  unlit.shadows = false;
  const Eigen::Vector3d behind(2.6, 1.9, 0.0);
  const auto floor_hit = scene.raycast(behind + Eigen::Vector3d(0, 0, 0.5), {0, 0, -1});
  ASSERT_TRUE(floor_hit);
  const float shadowed = scene.shade(*floor_hit, 0.004).sum();
  const float lit = SimScene(unlit).shade(*floor_hit, 0.004).sum();
  EXPECT_LT(shadowed, 0.8f * lit);
}

TEST(SimScene, SeedChangesTexturesNotGeometry) {
  SimScene::Config other;
  other.seed = 7;
  const SimScene a, b(other);
  const auto hit_a = a.raycast({0, 0, 1.4}, {1, 0.2, -0.1});
  const auto hit_b = b.raycast({0, 0, 1.4}, {1, 0.2, -0.1});
  ASSERT_TRUE(hit_a && hit_b);
  EXPECT_EQ(hit_a->distance_m, hit_b->distance_m);
  EXPECT_GT((a.shade(*hit_a, 0.003) - b.shade(*hit_b, 0.003)).cwiseAbs().maxCoeff(), 1e-3f);
}

TEST(SimScene, SurfacePointsLieOnVisibleSurfaces) {
  const SimScene scene;
  const double spacing = 0.05;
  const auto points = scene.sampleSurfacePoints(spacing);
  // Room faces alone: 2 * (6 * 5 + 6 * 2.8 + 5 * 2.8) m^2 = 121.6 m^2.
  EXPECT_GT(points.size(), static_cast<std::size_t>(0.9 * 121.6 / (spacing * spacing)));
  std::map<int, int> per_surface;
  for (const SurfacePoint& s : points) {
    ++per_surface[s.surface_id];
    EXPECT_TRUE(scene.bounds().contains(s.point_W));
    EXPECT_TRUE(scene.isFree(s.point_W + 0.002 * s.normal_W));
    // Shooting back at the point from just in front of it lands on it.
    const auto hit = scene.raycast(s.point_W + 0.02 * s.normal_W, -s.normal_W);
    ASSERT_TRUE(hit);
    EXPECT_EQ(hit->surface_id, s.surface_id);
    EXPECT_NEAR(hit->distance_m, 0.02, 1e-6);
    EXPECT_GE(s.rgb.minCoeff(), 0.0f);
    EXPECT_LE(s.rgb.maxCoeff(), 1.0f);
    // No point on the floor under the crate.
    EXPECT_FALSE(s.point_W.z() < 1e-6 && std::abs(s.point_W.x() - 2.1) < 0.35 &&
                 std::abs(s.point_W.y() - 1.6) < 0.3);
  }
  EXPECT_EQ(static_cast<int>(per_surface.size()), scene.surfaceCount());  // every surface seen
  const auto finer = scene.sampleSurfacePoints(spacing / 2);
  EXPECT_NEAR(static_cast<double>(finer.size()) / points.size(), 4.0, 0.2);
  EXPECT_THROW(scene.sampleSurfacePoints(0.0), Error);
  EXPECT_THROW(scene.sampleSurfacePoints(2.0), Error);
}

}  // namespace
}  // namespace carve::sim
