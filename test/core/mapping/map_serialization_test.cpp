#include "carve_ros/core/mapping/map_serialization.h"

#include <gtest/gtest.h>

#include <filesystem>

#include <octomap/OcTree.h>

#include "carve_ros/core/common/error.h"
#include "carve_ros/core/mapping/map_agreement.h"
#include "carve_ros/core/mapping/octomap_integrator.h"
#include "synthetic_room.h"

namespace carve::mapping {
namespace {

OctomapIntegrator& roomMap() {
  static OctomapIntegrator* map = [] {
    auto* m = new OctomapIntegrator(OctomapIntegrator::Config{});
    test::SyntheticRoom room;
    for (const auto& T : test::SyntheticRoom::poses()) {
      m->integrate(room.render(T).transformed(T), T.translation());
    }
    return m;
  }();
  return *map;
}

std::filesystem::path tempPath(const std::string& name) {
  return std::filesystem::temp_directory_path() /
         ("carve_mapping_" + std::to_string(::getpid()) + "_" + name);
}

TEST(MapSerialization, BinaryFileRoundTripsThroughReadBinary) {
  const OctomapIntegrator& map = roomMap();
  const auto path = tempPath("map.bt");
  map.save(path.string());
  octomap::OcTree read(0.1);
  ASSERT_TRUE(read.readBinary(path.string()));
  EXPECT_DOUBLE_EQ(read.getResolution(), map.tree().getResolution());
  const MapAgreement agreement = compareMaps(map.tree(), read);
  EXPECT_EQ(agreement.agree, agreement.known_union) << agreement.toString();
  EXPECT_EQ(agreement.occupied_a, agreement.occupied_b);
  // Written again, the read tree gives the same bytes: nothing was lost or reordered.
  EXPECT_EQ(serializeBinary(read).data, serializeBinary(map.tree()).data);
  // The live map was not modified by saving (writeBinaryConst keeps probabilities).
  const auto* node = map.ocTree()->search(2.01, 0.02, 1.02);
  ASSERT_NE(node, nullptr);
  EXPECT_LT(node->getOccupancy(), 0.97 + 1e-6);
  std::filesystem::remove(path);
}

TEST(MapSerialization, FullFileKeepsProbabilities) {
  const OctomapIntegrator& map = roomMap();
  const auto path = tempPath("map.ot");
  map.save(path.string());
  const auto read = loadMap(path.string());
  const auto* tree = dynamic_cast<const octomap::OcTree*>(read.get());
  ASSERT_NE(tree, nullptr);
  std::size_t n = 0;
  for (auto it = map.ocTree()->begin_leafs(), end = map.ocTree()->end_leafs(); it != end; ++it) {
    const auto* node = tree->search(it.getKey());
    ASSERT_NE(node, nullptr);
    EXPECT_FLOAT_EQ(node->getLogOdds(), it->getLogOdds());
    ++n;
  }
  EXPECT_EQ(n, computeMapStats(*tree).num_leaf_nodes);
  std::filesystem::remove(path);
}

TEST(MapSerialization, BadExtensionIsAnError) {
  try {
    roomMap().save(tempPath("map.png").string());
    FAIL() << "expected carve::Error";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find(".bt"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find(".png"), std::string::npos) << e.what();
  }
  EXPECT_THROW(roomMap().save("/nonexistent_dir/x/map.bt"), Error);
}

TEST(MapSerialization, MessagePayloadRoundTrips) {
  const OctomapIntegrator& map = roomMap();
  const OctomapMessageData binary = serializeBinary(map.tree());
  EXPECT_EQ(binary.id, "OcTree");
  EXPECT_TRUE(binary.binary);
  EXPECT_DOUBLE_EQ(binary.resolution_m, 0.05);
  EXPECT_FALSE(binary.data.empty());
  const auto from_binary = deserialize(binary);
  const MapAgreement a = compareMaps(map.tree(), *from_binary);
  EXPECT_EQ(a.agree, a.known_union);
  const OctomapMessageData full = serializeFull(map.tree());
  EXPECT_FALSE(full.binary);
  EXPECT_GT(full.data.size(), binary.data.size());
  const auto from_full = deserialize(full);
  EXPECT_EQ(computeMapStats(*from_full).known_voxels, map.stats().known_voxels);
  OctomapMessageData bad = binary;
  bad.id = "CountingOcTree";
  EXPECT_THROW(deserialize(bad), Error);
}

TEST(MapStats, CountsVoxelsAtTheFinestLevel) {
  const MapStats stats = roomMap().stats();
  EXPECT_EQ(stats.known_voxels, stats.occupied_voxels + stats.free_voxels);
  EXPECT_GT(stats.occupied_voxels, 1000u);
  EXPECT_GT(stats.memory_bytes, 0u);
  // A pruned copy has fewer nodes but the same voxels.
  octomap::OcTree pruned(*roomMap().ocTree());
  pruned.prune();
  const MapStats pruned_stats = computeMapStats(pruned);
  EXPECT_LE(pruned_stats.num_nodes, stats.num_nodes);
  EXPECT_EQ(pruned_stats.known_voxels, stats.known_voxels);
  EXPECT_EQ(pruned_stats.occupied_voxels, stats.occupied_voxels);
}

}  // namespace
}  // namespace carve::mapping
