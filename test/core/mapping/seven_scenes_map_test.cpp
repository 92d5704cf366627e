// Real data: 7-Scenes redkitchen with ground-truth depth and poses (../shared/data).
#include <gtest/gtest.h>

#include <octomap/OcTree.h>

#include "carve_ros/core/dataset/dataset.h"
#include "carve_ros/core/mapping/keyframe_cloud_store.h"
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

// What the keyframe store costs on real data: 640x480 depth clouds (with colour, as the ROS
// cloud carries) at stride 2, one keyframe every 0.5 s (every 15th frame at 30 fps), decimated
// at the default 2.5 cm. Prints bytes per keyframe and per hour, then checks that a byte budget
// holds over an hour's worth of keyframes (7200).
TEST(SevenScenesMap, KeyframeStoreBytesPerHourAndBudget) {
  CARVE_REQUIRE_SHARED(dir, "data/7scenes_redkitchen");
  const auto data = dataset::openDataset("7scenes:" + dir.string());
  KeyframeCloudStore::Config config;  // defaults: 2.5 cm decimation, colours kept
  KeyframeCloudStore store(config);
  std::vector<std::shared_ptr<const CompressedCloud>> clouds;
  std::vector<Eigen::Isometry3d> poses;
  std::size_t raw_points = 0;
  for (std::size_t index = 0; index < data->size() && clouds.size() < 40; index += 15) {
    const Frame frame = data->frame(index);
    const auto& gt = frame.ground_truth;
    ASSERT_TRUE(gt.T_W_C && gt.camera);
    ASSERT_EQ(gt.depth_m.cols, 640);
    cv::Mat rgb = frame.rgb;
    if (rgb.size() != gt.depth_m.size()) rgb = cv::Mat();
    const PointCloud cloud_C = depthToPointCloud(gt.depth_m, *gt.camera, rgb, 2);
    raw_points += cloud_C.size();
    const auto& entry = store.add(static_cast<KeyframeId>(index), cloud_C, *gt.T_W_C);
    clouds.push_back(entry.cloud_C);
    poses.push_back(*gt.T_W_C);
  }
  ASSERT_GE(clouds.size(), 20u);
  const double keyframes = static_cast<double>(store.size());
  const double bytes_per_keyframe = store.memoryBytes() / keyframes;
  const double points_per_keyframe = store.totalPoints() / keyframes;
  std::cout << "7-Scenes 640x480 stride 2, 2.5 cm decimation: " << raw_points / keyframes
            << " points in, " << points_per_keyframe << " stored, " << bytes_per_keyframe
            << " B per keyframe (" << bytes_per_keyframe / points_per_keyframe
            << " B/point); one keyframe per 0.5 s: " << bytes_per_keyframe * 7200.0 / 1e6
            << " MB per hour\n";
  EXPECT_LT(points_per_keyframe, 0.5 * raw_points / keyframes);  // decimation does work
  EXPECT_LT(bytes_per_keyframe, 9.0 * points_per_keyframe + 512.0);

  // An hour of keyframes under a 16 MB budget: never above it, the newest kept.
  config.max_bytes = 16u << 20;
  KeyframeCloudStore bounded(config);
  std::size_t peak = 0;
  for (KeyframeId id = 0; id < 7200; ++id) {
    const std::size_t k = static_cast<std::size_t>(id) % clouds.size();
    bounded.addCompressed(id, clouds[k], poses[k]);
    peak = std::max(peak, bounded.memoryBytes());
  }
  std::cout << "7200 keyframes under max_bytes = 16 MB: " << bounded.size() << " kept ("
            << bounded.stats().dropped << " dropped, " << bounded.numThinnings()
            << " halvings), peak " << peak / 1e6 << " MB\n";
  EXPECT_LE(peak, config.max_bytes);
  EXPECT_TRUE(bounded.contains(7199));
  EXPECT_EQ(bounded.size() + bounded.numDropped(), 7200u);
}

}  // namespace
}  // namespace carve::mapping
