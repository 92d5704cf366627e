#include "carve_ros/core/mapping/incremental_map_renderer.h"

#include <gtest/gtest.h>

#include <cmath>
#include <map>
#include <string>
#include <vector>

#include <octomap/ColorOcTree.h>
#include <octomap/OcTree.h>

#include "carve_ros/core/common/error.h"
#include "carve_ros/core/mapping/octomap_integrator.h"
#include "carve_ros/core/mapping/octomap_mapper.h"
#include "synthetic_room.h"

namespace carve::mapping {
namespace {

using test::SyntheticRoom;

IncrementalMapRenderer::Config rendererConfig() {
  IncrementalMapRenderer::Config config;
  config.occupied.min_z_m = 0.3;  // leave the floor out of the centres, as users often do
  config.occupied.max_z_m = 2.4;
  config.projection.min_height_m = 0.1;
  config.projection.max_height_m = 2.0;
  config.ground = GroundReference::kAuto;
  return config;
}

// The rendering MapPublisher produced before: every output from a full walk of the tree.
MapRendering fullRendering(const octomap::AbstractOccupancyOcTree& tree,
                           const IncrementalMapRenderer::Config& config) {
  MapRendering r;
  r.binary = std::make_shared<OctomapMessageData>(serializeBinary(tree));
  r.full = std::make_shared<OctomapMessageData>(serializeFull(tree));
  r.occupied = std::make_shared<OccupiedVoxels>(collectOccupiedVoxels(tree, config.occupied));
  ProjectionConfig projection = config.projection;
  if (config.ground == GroundReference::kAuto) {
    projection.ground_z_m = estimateGroundLevel(tree, config.ground_options);
  } else if (config.ground == GroundReference::kZero) {
    projection.ground_z_m = 0.0;
  }
  r.ground_z_m = projection.ground_z_m;
  r.grid = std::make_shared<OccupancyGrid2D>(projectMap(tree, projection));
  r.stats = computeMapStats(tree);
  return r;
}

void expectSameRendering(const MapRendering& expected, const MapRendering& actual,
                         const std::string& when) {
  SCOPED_TRACE(when);
  ASSERT_TRUE(actual.binary && actual.full && actual.occupied && actual.grid);
  EXPECT_EQ(actual.binary->id, expected.binary->id);
  EXPECT_EQ(actual.binary->resolution_m, expected.binary->resolution_m);
  EXPECT_TRUE(actual.binary->binary);
  EXPECT_FALSE(actual.full->binary);
  EXPECT_EQ(actual.binary->data.size(), expected.binary->data.size());
  EXPECT_TRUE(actual.binary->data == expected.binary->data) << "binary serialisation differs";
  EXPECT_EQ(actual.full->data.size(), expected.full->data.size());
  EXPECT_TRUE(actual.full->data == expected.full->data) << "full serialisation differs";
  ASSERT_EQ(actual.occupied->levels.size(), expected.occupied->levels.size());
  for (std::size_t d = 0; d < expected.occupied->levels.size(); ++d) {
    const auto& a = actual.occupied->levels[d];
    const auto& e = expected.occupied->levels[d];
    EXPECT_EQ(a.depth, e.depth);
    EXPECT_EQ(a.size_m, e.size_m);
    ASSERT_EQ(a.centers_W.size(), e.centers_W.size()) << "depth " << d;
    EXPECT_TRUE(a.centers_W == e.centers_W) << "centres differ at depth " << d;
    EXPECT_TRUE(a.colors == e.colors) << "colours differ at depth " << d;
  }
  EXPECT_EQ(actual.ground_z_m, expected.ground_z_m);
  const OccupancyGrid2D& ga = *actual.grid;
  const OccupancyGrid2D& ge = *expected.grid;
  EXPECT_EQ(ga.resolution_m, ge.resolution_m);
  EXPECT_EQ(ga.width, ge.width);
  EXPECT_EQ(ga.height, ge.height);
  EXPECT_EQ(ga.origin_W, ge.origin_W);
  EXPECT_EQ(ga.min_key_x, ge.min_key_x);
  EXPECT_EQ(ga.min_key_y, ge.min_key_y);
  EXPECT_TRUE(ga.data == ge.data) << "projected grid differs";
  const MapStats& sa = actual.stats;
  const MapStats& se = expected.stats;
  EXPECT_EQ(sa.resolution_m, se.resolution_m);
  EXPECT_EQ(sa.num_nodes, se.num_nodes);
  EXPECT_EQ(sa.num_leaf_nodes, se.num_leaf_nodes);
  EXPECT_EQ(sa.known_voxels, se.known_voxels);
  EXPECT_EQ(sa.occupied_voxels, se.occupied_voxels);
  EXPECT_EQ(sa.free_voxels, se.free_voxels);
  EXPECT_EQ(sa.memory_bytes, se.memory_bytes);
}

// Cameras walking through the room and around it, so blocks appear, change and saturate.
std::vector<Scan> walkScans(bool colored, int n = 10) {
  SyntheticRoom room;
  std::vector<Scan> scans;
  for (int i = 0; i < n; ++i) {
    const double a = 2.0 * M_PI * i / n;
    const Eigen::Isometry3d T = SyntheticRoom::lookAt(
        {-0.8 + 1.6 * i / std::max(1, n - 1), 0.4 * std::sin(a), 1.0 + 0.3 * std::cos(a)},
        {std::cos(a), std::sin(a), -0.35});
    Scan s;
    s.points_W = room.render(T, 64, 48, 36.0).transformed(T);
    if (colored) {
      for (const auto& p : s.points_W.points) {
        s.points_W.colors.push_back({static_cast<std::uint8_t>(40 * (i % 5)),
                                     static_cast<std::uint8_t>(100 + 50 * std::fabs(p.z())),
                                     static_cast<std::uint8_t>(i * 20)});
      }
    }
    s.sensor_origin_W = T.translation();
    scans.push_back(std::move(s));
  }
  return scans;
}

void runSeries(bool colored) {
  OctomapIntegrator::Config config;
  config.color = colored;
  OctomapIntegrator map(config);
  const auto render_config = rendererConfig();
  IncrementalMapRenderer renderer(render_config);

  // An empty map renders like an empty tree.
  renderer.update(map.tree(), map.takeChanges());
  expectSameRendering(fullRendering(map.tree(), render_config), renderer.rendering(), "empty");

  const auto scans = walkScans(colored);
  for (std::size_t i = 0; i < scans.size(); ++i) {
    map.integrate(scans[i].points_W, scans[i].sensor_origin_W);
    const auto stats = renderer.update(map.tree(), map.takeChanges());
    EXPECT_GT(stats.blocks, 0u);
    expectSameRendering(fullRendering(map.tree(), render_config), renderer.rendering(),
                        "after scan " + std::to_string(i));
  }
  // Deletions: a cleared box (occupied -> free) ...
  map.clearBoundingBox(Eigen::Vector3d(1.5, -1.0, 0.0), Eigen::Vector3d(2.2, 1.0, 2.0));
  renderer.update(map.tree(), map.takeChanges());
  expectSameRendering(fullRendering(map.tree(), render_config), renderer.rendering(),
                      "after clear_bbx");
  // ... a prune (nodes merged, same voxels) and scans into the pruned tree (nodes expanded) ...
  map.prune();
  renderer.update(map.tree(), map.takeChanges());
  expectSameRendering(fullRendering(map.tree(), render_config), renderer.rendering(),
                      "after prune");
  for (int i = 0; i < 3; ++i) map.integrate(scans[i].points_W, scans[i].sensor_origin_W);
  renderer.update(map.tree(), map.takeChanges());
  expectSameRendering(fullRendering(map.tree(), render_config), renderer.rendering(),
                      "after scans into the pruned tree");
  // ... and a reset.
  map.reset();
  renderer.update(map.tree(), map.takeChanges());
  expectSameRendering(fullRendering(map.tree(), render_config), renderer.rendering(),
                      "after reset");
  map.integrate(scans[4].points_W, scans[4].sensor_origin_W);
  renderer.update(map.tree(), map.takeChanges());
  expectSameRendering(fullRendering(map.tree(), render_config), renderer.rendering(),
                      "after a scan into the reset map");
}

TEST(IncrementalMapRenderer, EqualsFullRenderAfterInsertionsAndDeletions) { runSeries(false); }

TEST(IncrementalMapRenderer, EqualsFullRenderForColorTrees) { runSeries(true); }

TEST(IncrementalMapRenderer, GroundReferencesAndUnboundedCentres) {
  for (const GroundReference ground : {GroundReference::kZero, GroundReference::kNone}) {
    OctomapIntegrator map(OctomapIntegrator::Config{});
    IncrementalMapRenderer::Config config;
    config.ground = ground;
    IncrementalMapRenderer renderer(config);
    for (const auto& s : walkScans(false, 4)) {
      map.integrate(s.points_W, s.sensor_origin_W);
      renderer.update(map.tree(), map.takeChanges());
      expectSameRendering(fullRendering(map.tree(), config), renderer.rendering(), "scan");
    }
  }
}

TEST(IncrementalMapRenderer, UnchangedOutputsKeepTheirVersion) {
  OctomapIntegrator map(OctomapIntegrator::Config{});
  IncrementalMapRenderer renderer(rendererConfig());
  const auto scans = walkScans(false, 3);
  map.integrate(scans[0].points_W, scans[0].sensor_origin_W);
  renderer.update(map.tree(), map.takeChanges());
  const MapRendering first = renderer.rendering();
  EXPECT_EQ(first.binary_version, 1u);
  EXPECT_EQ(first.grid_version, 1u);
  // Nothing changed: no output moves.
  const auto same = renderer.update(map.tree(), map.takeChanges());
  EXPECT_FALSE(same.changed);
  EXPECT_EQ(same.blocks_rendered, 0u);
  EXPECT_EQ(renderer.rendering().binary_version, first.binary_version);
  EXPECT_EQ(renderer.rendering().full_version, first.full_version);
  EXPECT_EQ(renderer.rendering().occupied_version, first.occupied_version);
  EXPECT_EQ(renderer.rendering().grid_version, first.grid_version);
  EXPECT_EQ(renderer.rendering().binary.get(), first.binary.get());  // not rebuilt
  // A new scan changes the full serialisation.
  map.integrate(scans[1].points_W, scans[1].sensor_origin_W);
  const auto changed = renderer.update(map.tree(), map.takeChanges());
  EXPECT_TRUE(changed.changed);
  EXPECT_GT(changed.blocks_rendered, 0u);
  EXPECT_LT(changed.blocks_rendered, changed.blocks + 1);
  EXPECT_GT(renderer.rendering().full_version, first.full_version);
}

TEST(IncrementalMapRenderer, ChangedBlocksLeaveOutClampedReupdates) {
  OctomapIntegrator map(OctomapIntegrator::Config{});
  const auto scan = walkScans(false, 1)[0];
  map.integrate(scan.points_W, scan.sensor_origin_W);
  const MapChanges first = map.takeChanges();
  EXPECT_GT(first.num_updates, 0u);
  EXPECT_GT(first.blocks.size(), 0u);
  EXPECT_TRUE(std::is_sorted(first.blocks.begin(), first.blocks.end()));
  // The same scan again and again: free and occupied voxels reach their clamping bounds, after
  // which the updates change nothing and no block is reported, though voxels were updated.
  MapChanges last;
  for (int i = 0; i < 12; ++i) {
    map.integrate(scan.points_W, scan.sensor_origin_W);
    last = map.takeChanges();
  }
  EXPECT_GT(last.num_updates, 0u);
  EXPECT_TRUE(last.blocks.empty()) << last.blocks.size() << " blocks still changing";
}

TEST(IncrementalMapRenderer, SlicedUpdatesOfAMapperAreConsistent) {
  OctomapMapper::Config config;
  OctomapMapper mapper(config);
  IncrementalMapRenderer::Config render_config = rendererConfig();
  render_config.slice_s = 1e-9;  // one block per lock hold
  IncrementalMapRenderer renderer(render_config);
  SyntheticRoom room;
  const auto poses = SyntheticRoom::poses();
  for (std::size_t i = 0; i < poses.size(); ++i) {
    mapper.insertKeyframe(static_cast<KeyframeId>(i), room.render(poses[i], 64, 48, 36.0),
                          poses[i]);
    const auto stats = renderer.update(mapper);
    EXPECT_TRUE(stats.rendered);
    EXPECT_EQ(stats.slices, static_cast<int>(stats.blocks_rendered));
    const MapRendering expected = mapper.withMap(
        [&](const OctomapIntegrator& map) { return fullRendering(map.tree(), render_config); });
    expectSameRendering(expected, renderer.rendering(), "keyframe " + std::to_string(i));
  }
  EXPECT_EQ(mapper.lockWaitStats().inserts, poses.size());
  // No change: nothing locked for long, nothing rendered.
  const auto idle = renderer.update(mapper);
  EXPECT_FALSE(idle.rendered);
  // A rebuild swaps the trees: everything is rendered again.
  std::map<KeyframeId, Eigen::Isometry3d> moved;
  for (std::size_t i = 0; i < poses.size(); ++i) {
    moved[static_cast<KeyframeId>(i)] = Eigen::Translation3d(0.1, 0.0, 0.0) * poses[i];
  }
  mapper.updatePoses(moved);
  mapper.waitForRebuild();
  const auto rebuilt = renderer.update(mapper);
  EXPECT_EQ(rebuilt.blocks_rendered, rebuilt.blocks);
  const MapRendering expected = mapper.withMap(
      [&](const OctomapIntegrator& map) { return fullRendering(map.tree(), render_config); });
  expectSameRendering(expected, renderer.rendering(), "after the rebuild");
}

TEST(IncrementalMapRenderer, RejectsBadConfig) {
  IncrementalMapRenderer::Config config;
  config.slice_s = 0.0;
  EXPECT_THROW(IncrementalMapRenderer{config}, Error);
  config = {};
  config.max_slices = 0;
  EXPECT_NE(config.validate().find("max_slices"), std::string::npos);
}

}  // namespace
}  // namespace carve::mapping
