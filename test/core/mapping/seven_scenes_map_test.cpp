// Real data: 7-Scenes redkitchen with ground-truth depth and poses (../shared/data).
#include <gtest/gtest.h>

#include <octomap/OcTree.h>

#include "carve_ros/core/dataset/dataset.h"
#include "carve_ros/core/mapping/map_agreement.h"
#include "carve_ros/core/mapping/octomap_integrator.h"
#include "carve_ros/core/mapping/octomap_mapper.h"
#include "carve_ros/core/mapping/point_cloud.h"
#include "synthetic_room.h"
#include "test_support.h"

namespace carve::mapping {
namespace {

struct GtFrame {
  PointCloud cloud_C;
  Eigen::Isometry3d T_W_C;
};

GtFrame loadFrame(const dataset::Dataset& data, std::size_t index, int stride) {
  const Frame frame = data.frame(index);
  const auto& gt = frame.ground_truth;
  EXPECT_FALSE(gt.depth_m.empty());
  EXPECT_TRUE(gt.T_W_C && gt.camera);
  return GtFrame{depthToPointCloud(gt.depth_m, *gt.camera, cv::Mat(), stride), *gt.T_W_C};
}

TEST(SevenScenesMap, AgreesWithInsertPointCloudAndLiesOnTheSurface) {
  CARVE_REQUIRE_SHARED(dir, "data/7scenes_redkitchen");
  const auto data = dataset::openDataset("7scenes:" + dir.string());
  ASSERT_GE(data->size(), 300u);
  OctomapIntegrator::Config config;
  config.max_range_m = 4.0;
  OctomapIntegrator ours(config);
  octomap::OcTree baseline = test::makeBaselineTree(config);
  OctomapMapper::Config mapper_config;
  mapper_config.integrator = config;
  OctomapMapper mapper(mapper_config);
  std::vector<GtFrame> surface;  // frames half-way between the integrated ones
  for (std::size_t index = 0; index < 300; index += 30) {
    const GtFrame f = loadFrame(*data, index, 1);
    ASSERT_GT(f.cloud_C.size(), 100000u);
    const PointCloud points_W = f.cloud_C.transformed(f.T_W_C);
    ours.integrate(points_W, f.T_W_C.translation());
    test::insertBaseline(&baseline, points_W, f.T_W_C.translation(), config.max_range_m);
    mapper.insertKeyframe(static_cast<KeyframeId>(index), f.cloud_C, f.T_W_C);
    surface.push_back(loadFrame(*data, index + 15, 2));
  }
  const MapAgreement agreement = compareMaps(ours.tree(), baseline);
  std::cout << "ours vs insertPointCloud: " << agreement.toString() << "\n";
  EXPECT_GE(agreement.fraction(), 0.99) << agreement.toString();
  mapper.withMap([&](const OctomapIntegrator& m) {
    const MapAgreement stored = compareMaps(m.tree(), baseline);
    std::cout << "mapper (decimated stored clouds) vs insertPointCloud: " << stored.toString()
              << "\n";
    EXPECT_GE(stored.fraction(), 0.985) << stored.toString();
  });

  // Occupied voxels within one voxel of a ground-truth surface point of other frames.
  octomap::KeySet surface_keys;
  for (const auto& f : surface) {
    for (const auto& p : f.cloud_C.transformed(f.T_W_C).points) {
      octomap::OcTreeKey key;
      if (baseline.coordToKeyChecked(octomap::point3d(p.x(), p.y(), p.z()), key)) {
        surface_keys.insert(key);
      }
    }
  }
  std::size_t occupied = 0, near = 0;
  const octomap::OcTree& tree = *ours.ocTree();
  for (auto it = tree.begin_leafs(), end = tree.end_leafs(); it != end; ++it) {
    if (!tree.isNodeOccupied(*it)) continue;
    ++occupied;
    const octomap::OcTreeKey k = it.getKey();
    bool found = false;
    for (int dx = -1; dx <= 1 && !found; ++dx)
      for (int dy = -1; dy <= 1 && !found; ++dy)
        for (int dz = -1; dz <= 1 && !found; ++dz)
          found = surface_keys.count(octomap::OcTreeKey(k[0] + dx, k[1] + dy, k[2] + dz)) > 0;
    near += found;
  }
  ASSERT_GT(occupied, 10000u);
  const double fraction = static_cast<double>(near) / occupied;
  std::cout << "occupied voxels near the surface of the in-between frames: " << fraction * 100.0
            << "% of " << occupied << "\n";
  EXPECT_GE(fraction, 0.95);
}

}  // namespace
}  // namespace carve::mapping
