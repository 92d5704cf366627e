#include "carve_ros/core/stream/map_alignment.h"

#include <cmath>
#include <iostream>

#include <gtest/gtest.h>

#include "carve_ros/core/common/error.h"
#include "carve_ros/core/dataset/dataset.h"
#include "carve_ros/core/geometry/gravity.h"
#include "carve_ros/core/geometry/surface_normals.h"
#include "test_support.h"

namespace carve::stream {
namespace {

double angleDeg(const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
  return std::acos(std::clamp(a.normalized().dot(b.normalized()), -1.0, 1.0)) * 180.0 / M_PI;
}

// A first window as the pipeline outputs it: poses and depth in the chain frame, which is the
// first camera's optical frame. Returns T_W_chain (dataset world <- chain) through *T_W_chain.
WindowResult firstWindow(const dataset::Dataset& data, const std::vector<std::size_t>& indices,
                         Eigen::Isometry3d* T_W_chain) {
  WindowResult window;
  window.first_in_chain = true;
  for (const std::size_t i : indices) {
    const Frame f = data.frame(i);
    if (window.frames.empty()) *T_W_chain = *f.ground_truth.T_W_C;
    FrameOutput out;
    out.stamp_ns = f.stamp_ns;
    out.T_W_C = T_W_chain->inverse() * *f.ground_truth.T_W_C;
    out.depth = f.ground_truth.depth_m;
    out.camera = *f.ground_truth.camera;
    window.frames.push_back(out);
  }
  return window;
}

TEST(MapAlignment, NamesRoundTripAndUnknownNamesAreListed) {
  for (const auto& [name, mode] : mapAlignmentNames()) {
    EXPECT_EQ(mapAlignmentFromName(name), mode);
    EXPECT_EQ(mapAlignmentName(mode), name);
  }
  try {
    mapAlignmentFromName("level");
    FAIL() << "no throw";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("'level', expected one of: gravity, odom, camera"),
              std::string::npos)
        << e.what();
  }
}

TEST(MapAlignment, GravityLevelsTheBuiltInRoom) {
  // The built-in scene's world has z up and its floor at z = 0.
  const auto data = dataset::openDataset("sim:frames=40,width=160,height=120");
  Eigen::Isometry3d T_W_chain;
  const WindowResult window = firstWindow(*data, {0, 4, 8, 12, 16, 20}, &T_W_chain);
  MapAnchor anchor(MapAlignment::kGravity);
  EXPECT_FALSE(anchor.anchored());
  EXPECT_TRUE(anchor.observe(window));
  ASSERT_TRUE(anchor.anchored());
  EXPECT_GT(anchor.supportingNormals(), 1000);  // the floor was seen
  const Eigen::Isometry3d T_map_W = anchor.T_map_chain() * T_W_chain.inverse();
  EXPECT_LT(angleDeg(T_map_W.linear() * Eigen::Vector3d::UnitZ(), Eigen::Vector3d::UnitZ()), 0.5);
  // Origin at the first camera; the floor lies at minus the camera's height.
  const Eigen::Isometry3d T_map_C0 = anchor.T_map_chain() * window.frames.front().T_W_C;
  EXPECT_LT(T_map_C0.translation().norm(), 1e-9);
  const double height = T_W_chain.translation().z();
  EXPECT_NEAR((T_map_W * Eigen::Vector3d(0.5, 0.3, 0.0)).z(), -height, 0.05);

  // Later windows of the chain do not move the map; a new chain re-anchors; reset forgets.
  const Eigen::Isometry3d fixed = anchor.T_map_chain();
  WindowResult later = window;
  later.first_in_chain = false;
  later.frames.front().T_W_C = Eigen::Isometry3d::Identity();
  anchor.observe(later);
  EXPECT_TRUE(anchor.T_map_chain().isApprox(fixed));
  later.first_in_chain = true;
  later.frames.front().T_W_C.translation() = Eigen::Vector3d(1, 0, 0);
  anchor.observe(later);
  EXPECT_FALSE(anchor.T_map_chain().isApprox(fixed));
  anchor.reset();
  EXPECT_FALSE(anchor.anchored());
  EXPECT_TRUE(anchor.T_map_chain().isApprox(Eigen::Isometry3d::Identity()));
  WindowResult rejected = window;
  rejected.rejected = true;
  EXPECT_FALSE(anchor.observe(rejected));
}

TEST(MapAlignment, CameraAndOdomAnchors) {
  const auto data = dataset::openDataset("sim:frames=10,width=80,height=60");
  Eigen::Isometry3d T_W_chain;
  const WindowResult window = firstWindow(*data, {2, 5, 8}, &T_W_chain);
  const Eigen::Isometry3d& T_chain_C0 = window.frames.front().T_W_C;

  MapAnchor camera(MapAlignment::kCamera);
  camera.observe(window);
  EXPECT_TRUE((camera.T_map_chain() * T_chain_C0).isApprox(Eigen::Isometry3d::Identity()));

  // odom: map -> first camera equals odom -> first camera, so map and odom start equal.
  Eigen::Isometry3d T_odom_C0 = Eigen::Isometry3d::Identity();
  T_odom_C0.linear() = Eigen::AngleAxisd(-M_PI / 2, Eigen::Vector3d::UnitX()).matrix();
  T_odom_C0.translation() = Eigen::Vector3d(0.2, 0.0, 0.9);
  MapAnchor odom(MapAlignment::kOdom);
  EXPECT_TRUE(odom.observe(window, T_odom_C0));
  EXPECT_TRUE((odom.T_map_chain() * T_chain_C0).isApprox(T_odom_C0));
  // Without odometry it still anchors (levelled by gravity) and says so.
  MapAnchor no_odom(MapAlignment::kOdom);
  EXPECT_FALSE(no_odom.observe(window));
  EXPECT_TRUE(no_odom.anchored());
}

TEST(MapAlignment, GravityOnRealKitchenAgreesWithItsHorizontalSurfaces) {
  CARVE_REQUIRE_SHARED(dir, "data/7scenes_redkitchen");
  const auto data = dataset::openDataset("7scenes:" + dir.string());
  // Reference up: the dominant horizontal direction of the surface normals of 30 frames across
  // the sequence, starting from the poses' estimate (7-Scenes' world frame has no gravity).
  std::vector<Eigen::Isometry3d> poses;
  std::vector<Eigen::Vector3d> normals;
  for (std::size_t i = 0; i < data->size(); i += 10) {
    const Frame f = data->frame(i);
    poses.push_back(*f.ground_truth.T_W_C);
    const auto n = geometry::surfaceNormals(f.ground_truth.depth_m, *f.ground_truth.camera,
                                            *f.ground_truth.T_W_C, 8);
    normals.insert(normals.end(), n.begin(), n.end());
  }
  const auto reference =
      geometry::refineUpWithNormals(geometry::estimateUpFromCameras(poses), normals);
  ASSERT_GT(reference.supporting_normals, 5000);
  // The mean optical -y is pulled ~25 degrees off by the camera looking down at the counter.
  Eigen::Vector3d mean_minus_y = Eigen::Vector3d::Zero();
  for (const auto& T : poses) mean_minus_y -= T.rotation().col(1);
  EXPECT_GT(angleDeg(mean_minus_y, reference.up), 15.0);
  EXPECT_LT(angleDeg(geometry::estimateUpFromCameras(poses), reference.up), 7.0);

  // The anchor sees only a first window (8 keyframes over the first 80 frames).
  Eigen::Isometry3d T_W_chain;
  const WindowResult window = firstWindow(*data, {0, 10, 20, 30, 40, 50, 60, 70}, &T_W_chain);
  MapAnchor anchor(MapAlignment::kGravity);
  anchor.observe(window);
  const Eigen::Vector3d map_up_W =
      (anchor.T_map_chain() * T_W_chain.inverse()).linear().transpose().col(2);
  std::vector<Eigen::Isometry3d> first_poses;
  for (const auto& f : window.frames) first_poses.push_back(T_W_chain * f.T_W_C);
  std::cout << "[          ] first-window poses only: "
            << angleDeg(geometry::estimateUpFromCameras(first_poses), reference.up) << " deg\n";
  std::cout << "[          ] first-window up vs 30-frame horizontal surfaces: "
            << angleDeg(map_up_W, reference.up) << " deg (" << anchor.supportingNormals()
            << " normals)\n";
  // The horizontal mode itself moves by up to 7 degrees between quarters of this sequence (its
  // ground-truth poses drift; the first frames define its world), so this is the bound here;
  // the first window's poses alone are 30 degrees off (little yaw, some roll).
  EXPECT_LT(angleDeg(map_up_W, reference.up), 8.0);
  EXPECT_GT(angleDeg(geometry::estimateUpFromCameras(first_poses), reference.up), 20.0);
  EXPECT_GT(anchor.supportingNormals(), 5000);
}

}  // namespace
}  // namespace carve::stream
