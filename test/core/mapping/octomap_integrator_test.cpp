#include "carve_ros/core/mapping/octomap_integrator.h"

#include <gtest/gtest.h>

#include <octomap/ColorOcTree.h>
#include <octomap/OcTree.h>

#include "carve_ros/core/common/error.h"
#include "carve_ros/core/mapping/map_agreement.h"
#include "synthetic_room.h"

namespace carve::mapping {
namespace {

using test::SyntheticRoom;

struct RoomScans {
  std::vector<Scan> scans;
};

RoomScans roomScans() {
  RoomScans out;
  SyntheticRoom room;
  for (const auto& T_W_C : SyntheticRoom::poses()) {
    out.scans.push_back(Scan{room.render(T_W_C).transformed(T_W_C), T_W_C.translation()});
  }
  return out;
}

octomap::OcTree baselineOf(const std::vector<Scan>& scans,
                           const OctomapIntegrator::Config& config) {
  octomap::OcTree tree = test::makeBaselineTree(config);
  for (const auto& s : scans) {
    test::insertBaseline(&tree, s.points_W, s.sensor_origin_W, config.max_range_m);
  }
  return tree;
}

TEST(OctomapIntegrator, DefaultsAreOctomapServers) {
  const OctomapIntegrator::Config config;
  EXPECT_DOUBLE_EQ(config.resolution_m, 0.05);
  EXPECT_DOUBLE_EQ(config.prob_hit, 0.7);
  EXPECT_DOUBLE_EQ(config.prob_miss, 0.4);
  EXPECT_DOUBLE_EQ(config.clamping_min, 0.12);
  EXPECT_DOUBLE_EQ(config.clamping_max, 0.97);
  EXPECT_LT(config.max_range_m, 0.0);
  EXPECT_TRUE(config.validate().empty());
}

TEST(OctomapIntegrator, RejectsBadConfigNamingTheField) {
  OctomapIntegrator::Config config;
  config.prob_hit = 0.3;
  EXPECT_NE(config.validate().find("prob_hit"), std::string::npos);
  EXPECT_THROW(OctomapIntegrator{config}, Error);
  config = {};
  config.num_threads = 0;
  EXPECT_NE(config.validate().find("num_threads"), std::string::npos);
}

TEST(OctomapIntegrator, NonDiscretisedEqualsInsertPointCloudExactly) {
  const auto room = roomScans();
  for (double max_range : {-1.0, 2.0}) {
    OctomapIntegrator::Config config;
    config.discretize = false;
    config.max_range_m = max_range;
    OctomapIntegrator ours(config);
    for (const auto& s : room.scans) ours.integrate(s.points_W, s.sensor_origin_W);
    const octomap::OcTree baseline = baselineOf(room.scans, config);
    const MapAgreement agreement = compareMaps(ours.tree(), baseline);
    EXPECT_EQ(agreement.agree, agreement.known_union) << agreement.toString();
    // Same log-odds voxel by voxel, not just the same state.
    const octomap::OcTree& tree = *ours.ocTree();
    std::size_t compared = 0;
    for (auto it = tree.begin_leafs(), end = tree.end_leafs(); it != end; ++it) {
      const octomap::OcTreeNode* b = baseline.search(it.getKey());
      ASSERT_NE(b, nullptr);
      EXPECT_FLOAT_EQ(it->getLogOdds(), b->getLogOdds());
      ++compared;
    }
    EXPECT_GT(compared, 10000u);
  }
}

TEST(OctomapIntegrator, DiscretisedAgreesWithInsertPointCloudOn99PercentOfVoxels) {
  const auto room = roomScans();
  for (int threads : {1, 2, 3}) {
    OctomapIntegrator::Config config;
    config.num_threads = threads;
    OctomapIntegrator ours(config);
    for (const auto& s : room.scans) ours.integrate(s.points_W, s.sensor_origin_W);
    const octomap::OcTree baseline = baselineOf(room.scans, config);
    const MapAgreement agreement = compareMaps(ours.tree(), baseline);
    EXPECT_GE(agreement.fraction(), 0.99) << agreement.toString();
    // Discretisation only moves rays within their endpoint voxels: the hits are the same, and
    // only voxels hit in one scan and crossed in another can end up differently.
    EXPECT_NEAR(static_cast<double>(agreement.occupied_a), agreement.occupied_b,
                0.01 * agreement.occupied_b)
        << agreement.toString();
  }
}

TEST(OctomapIntegrator, ThreadCountDoesNotChangeTheMap) {
  const auto room = roomScans();
  OctomapIntegrator::Config one;
  one.num_threads = 1;
  OctomapIntegrator::Config four = one;
  four.num_threads = 4;
  OctomapIntegrator a(one), b(four);
  for (const auto& s : room.scans) {
    a.integrate(s.points_W, s.sensor_origin_W);
    b.integrate(s.points_W, s.sensor_origin_W);
  }
  const MapAgreement agreement = compareMaps(a.tree(), b.tree());
  EXPECT_EQ(agreement.agree, agreement.known_union);
  EXPECT_EQ(a.stats().num_nodes, b.stats().num_nodes);
}

TEST(OctomapIntegrator, BatchEqualsOneScanAtATime) {
  const auto room = roomScans();
  OctomapIntegrator::Config config;
  OctomapIntegrator one_by_one(config), batched(config);
  for (const auto& s : room.scans) one_by_one.integrate(s.points_W, s.sensor_origin_W);
  const IntegrationStats stats = batched.integrateBatch(room.scans);
  EXPECT_EQ(stats.points_in, room.scans.size() * room.scans[0].points_W.size());
  const octomap::OcTree& a = *one_by_one.ocTree();
  const octomap::OcTree& b = *batched.ocTree();
  ASSERT_EQ(a.size(), b.size());
  for (auto it = a.begin_leafs(), end = a.end_leafs(); it != end; ++it) {
    const auto* node = b.search(it.getKey());
    ASSERT_NE(node, nullptr);
    EXPECT_FLOAT_EQ(node->getLogOdds(), it->getLogOdds());
  }
}

TEST(OctomapIntegrator, InnerNodesMatchUpdateInnerOccupancy) {
  const auto room = roomScans();
  OctomapIntegrator ours(OctomapIntegrator::Config{});
  for (const auto& s : room.scans) ours.integrate(s.points_W, s.sensor_origin_W);
  octomap::OcTree copy(*ours.ocTree());
  copy.updateInnerOccupancy();
  std::size_t inner = 0;
  auto a = ours.ocTree()->begin_tree(), b = copy.begin_tree();
  for (; a != ours.ocTree()->end_tree() && b != copy.end_tree(); ++a, ++b) {
    ASSERT_EQ(a.getKey(), b.getKey());
    EXPECT_FLOAT_EQ(a->getLogOdds(), b->getLogOdds());
    if (!a.isLeaf()) ++inner;
  }
  EXPECT_GT(inner, 1000u);
}

TEST(OctomapIntegrator, PruningBetweenScansDoesNotChangeTheVoxels) {
  const auto room = roomScans();
  OctomapIntegrator plain(OctomapIntegrator::Config{}), pruned(OctomapIntegrator::Config{});
  for (const auto& s : room.scans) {
    plain.integrate(s.points_W, s.sensor_origin_W);
    pruned.integrate(s.points_W, s.sensor_origin_W);
    pruned.prune();
    EXPECT_LT(pruned.stats().num_nodes, plain.stats().num_nodes);
  }
  // Repeated scans drive free space to the clamping bound, where pruned nodes merge and later
  // updates hit the early-abort path.
  for (const auto& s : room.scans) {
    plain.integrate(s.points_W, s.sensor_origin_W);
    pruned.integrate(s.points_W, s.sensor_origin_W);
  }
  const octomap::OcTree& a = *plain.ocTree();
  const octomap::OcTree& b = *pruned.ocTree();
  std::size_t n = 0;
  for (auto it = a.begin_leafs(), end = a.end_leafs(); it != end; ++it, ++n) {
    const auto* node = b.search(it.getKey());
    ASSERT_NE(node, nullptr);
    ASSERT_FLOAT_EQ(node->getLogOdds(), it->getLogOdds());
  }
  EXPECT_EQ(n, a.getNumLeafNodes());
  EXPECT_EQ(pruned.stats().known_voxels, plain.stats().known_voxels);
  // And inner nodes are still the max of their children.
  octomap::OcTree fixed(b);
  fixed.updateInnerOccupancy();
  for (auto x = b.begin_tree(), y = fixed.begin_tree(); x != b.end_tree(); ++x, ++y) {
    ASSERT_FLOAT_EQ(x->getLogOdds(), y->getLogOdds());
  }
}

TEST(OctomapIntegrator, EndpointBeyondMaxRangeClearsUpToMaxRangeOnly) {
  OctomapIntegrator::Config config;
  config.max_range_m = 1.0;
  OctomapIntegrator ours(config);
  PointCloud cloud;
  cloud.points = {Eigen::Vector3f(3.02f, 0.02f, 0.02f), Eigen::Vector3f(0.52f, 0.52f, 0.02f)};
  ours.integrate(cloud, Eigen::Vector3d(0.02, 0.02, 0.02));
  const octomap::OcTree& tree = *ours.ocTree();
  // Far point: no hit, free up to (not including) the max-range voxel, unknown beyond.
  EXPECT_EQ(tree.search(3.02, 0.02, 0.02), nullptr);
  const auto* near = tree.search(0.52, 0.02, 0.02);
  ASSERT_NE(near, nullptr);
  EXPECT_FALSE(tree.isNodeOccupied(near));
  EXPECT_EQ(tree.search(1.52, 0.02, 0.02), nullptr);
  // In-range point: hit.
  const auto* hit = tree.search(0.52, 0.52, 0.02);
  ASSERT_NE(hit, nullptr);
  EXPECT_TRUE(tree.isNodeOccupied(hit));
  const MapAgreement agreement = compareMaps(ours.tree(), [&] {
    octomap::OcTree b = test::makeBaselineTree(config);
    test::insertBaseline(&b, cloud, Eigen::Vector3d(0.02, 0.02, 0.02), 1.0);
    return b;
  }());
  EXPECT_EQ(agreement.agree, agreement.known_union) << agreement.toString();
}

TEST(OctomapIntegrator, DropsLowConfidenceAndOutOfZRangePoints) {
  OctomapIntegrator::Config config;
  config.min_confidence = 0.5f;
  config.pointcloud_max_z_m = 1.0;
  OctomapIntegrator ours(config);
  PointCloud cloud;
  cloud.points = {Eigen::Vector3f(1.02f, 0.02f, 0.02f), Eigen::Vector3f(0.02f, 1.02f, 0.02f),
                  Eigen::Vector3f(0.02f, 0.02f, 1.52f)};
  cloud.confidence = {0.9f, 0.2f, 0.9f};
  const IntegrationStats stats = ours.integrate(cloud, Eigen::Vector3d(0.02, 0.02, 0.02));
  EXPECT_EQ(stats.points_in, 3u);
  EXPECT_EQ(stats.points_used, 1u);
  const octomap::OcTree& tree = *ours.ocTree();
  ASSERT_NE(tree.search(1.02, 0.02, 0.02), nullptr);
  EXPECT_TRUE(tree.isNodeOccupied(tree.search(1.02, 0.02, 0.02)));
  EXPECT_EQ(tree.search(0.02, 1.02, 0.02), nullptr);  // low confidence: no hit, no ray
  EXPECT_EQ(tree.search(0.02, 0.02, 1.52), nullptr);  // above pointcloud_max_z
  EXPECT_EQ(tree.search(0.02, 0.02, 0.77), nullptr);  // nor its ray
  cloud.confidence.pop_back();
  EXPECT_THROW(ours.integrate(cloud, Eigen::Vector3d::Zero()), Error);
}

TEST(OctomapIntegrator, ClearBoundingBoxFreesKnownVoxelsInsideOnly) {
  const auto room = roomScans();
  OctomapIntegrator ours(OctomapIntegrator::Config{});
  for (const auto& s : room.scans) ours.integrate(s.points_W, s.sensor_origin_W);
  const MapStats before = ours.stats();
  ours.takeChanges();
  const Eigen::Vector3d lo(1.5, -1.0, 0.0), hi(2.2, 1.0, 2.0);  // a slab of the +x wall
  ours.clearBoundingBox(lo, hi);
  const MapStats after = ours.stats();
  EXPECT_EQ(after.known_voxels, before.known_voxels);  // unknown stays unknown
  EXPECT_LT(after.occupied_voxels, before.occupied_voxels);
  const octomap::OcTree& tree = *ours.ocTree();
  for (auto it =
           tree.begin_leafs_bbx(octomap::point3d(1.5, -1.0, 0.0), octomap::point3d(2.2, 1.0, 2.0));
       it != tree.end_leafs_bbx(); ++it) {
    EXPECT_FALSE(tree.isNodeOccupied(*it));
  }
  ASSERT_NE(tree.search(-2.02, 0.02, 1.02), nullptr);  // the -x wall is untouched
  EXPECT_TRUE(tree.isNodeOccupied(tree.search(-2.02, 0.02, 1.02)));
  const MapChanges changes = ours.takeChanges();
  EXPECT_TRUE(changes.any());
  EXPECT_LE(changes.min_W.x(), 1.5);
  EXPECT_GE(changes.max_W.x(), 2.2);
  EXPECT_THROW(ours.clearBoundingBox(hi, lo), Error);
}

TEST(OctomapIntegrator, ChangesBoundTheUpdatedVoxels) {
  OctomapIntegrator ours(OctomapIntegrator::Config{});
  EXPECT_FALSE(ours.hasChanges());
  PointCloud cloud;
  cloud.points = {Eigen::Vector3f(1.02f, 0.52f, 0.27f)};
  ours.integrate(cloud, Eigen::Vector3d(0.02, 0.02, 0.02));
  const MapChanges changes = ours.takeChanges();
  EXPECT_EQ(changes.num_updates, ours.stats().known_voxels);
  EXPECT_NEAR(changes.min_W.x(), 0.0, 1e-9);
  EXPECT_NEAR(changes.max_W.x(), 1.05, 1e-9);
  EXPECT_NEAR(changes.max_W.z(), 0.30, 1e-9);
  EXPECT_FALSE(ours.takeChanges().any());
}

TEST(OctomapIntegrator, ColorTreeAveragesColours) {
  OctomapIntegrator::Config config;
  config.color = true;
  OctomapIntegrator ours(config);
  ASSERT_NE(ours.colorOcTree(), nullptr);
  EXPECT_EQ(ours.ocTree(), nullptr);
  EXPECT_EQ(ours.tree().getTreeType(), "ColorOcTree");
  PointCloud cloud;
  cloud.points = {Eigen::Vector3f(1.01f, 0.01f, 0.01f), Eigen::Vector3f(1.03f, 0.03f, 0.03f)};
  cloud.colors = {Rgb{200, 0, 10}, Rgb{100, 50, 30}};
  ours.integrate(cloud, Eigen::Vector3d(0.02, 0.02, 0.02));
  const auto* node = ours.colorOcTree()->search(1.02, 0.02, 0.02);
  ASSERT_NE(node, nullptr);
  EXPECT_TRUE(ours.colorOcTree()->isNodeOccupied(node));
  EXPECT_EQ(node->getColor().r, 150);
  EXPECT_EQ(node->getColor().g, 25);
  EXPECT_EQ(node->getColor().b, 20);
}

TEST(OctomapIntegrator, ResetEmptiesTheMap) {
  const auto room = roomScans();
  OctomapIntegrator ours(OctomapIntegrator::Config{});
  ours.integrate(room.scans[0].points_W, room.scans[0].sensor_origin_W);
  EXPECT_GT(ours.stats().known_voxels, 0u);
  ours.reset();
  EXPECT_EQ(ours.stats().known_voxels, 0u);
  EXPECT_TRUE(ours.takeChanges().full);
  ours.integrate(room.scans[0].points_W, room.scans[0].sensor_origin_W);
  EXPECT_GT(ours.stats().known_voxels, 0u);
}

}  // namespace
}  // namespace carve::mapping
