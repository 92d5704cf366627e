#include "carve_ros/core/eval/cloud_metrics.h"

#include <cmath>
#include <random>

#include <gtest/gtest.h>

#include "../../../src/core/eval/internal/kd_tree.h"
#include "carve_ros/core/common/error.h"
#include "eval_fixtures.h"

namespace carve::eval {
namespace {

using test::cloudOf;

// Points on the surface of a 2 x 1.5 x 1 m box (a room-like shape ICP can lock onto).
PointCloud boxSurface(int n, unsigned seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> u(0.0f, 1.0f);
  const Eigen::Vector3f size(2.0f, 1.5f, 1.0f);
  PointCloud c;
  for (int i = 0; i < n; ++i) {
    Eigen::Vector3f p(u(rng) * size.x(), u(rng) * size.y(), u(rng) * size.z());
    const int face = i % 6;
    p[face / 2] = (face % 2) ? size[face / 2] : 0.0f;
    c.points.push_back(p);
  }
  return c;
}

TEST(CloudMetrics, FscoreHandComputed) {
  // P = 1/3 (one of three pred within 5 cm), R = 1 -> F = 2 (1/3) / (4/3) = 0.5.
  EXPECT_NEAR(fscore({0.01f, 0.1f, 0.3f}, {0.02f, 0.04f}, 0.05), 0.5, 1e-12);
  EXPECT_DOUBLE_EQ(fscore({1.0f}, {1.0f}, 0.05), 0.0);
}

TEST(CloudMetrics, AccuracyCompletionChamferHandComputed) {
  // gt {(0,0,0), (1,0,0)}, pred {(0,0,0.1), (1,0,0), (5,0,0)}:
  // pred -> gt: 0.1, 0, 4 -> accuracy 4.1 / 3; gt -> pred: 0.1, 0 -> completion 0.05;
  // chamfer (1.366667 + 0.05) / 2 = 0.708333.
  // F@5cm: P 1/3, R 1/2 -> 0.4; F@25cm and F@50cm: P 2/3, R 1 -> 0.8.
  const auto gt = cloudOf({{0, 0, 0}, {1, 0, 0}});
  const auto pred = cloudOf({{0, 0, 0.1f}, {1, 0, 0}, {5, 0, 0}});
  CloudEvalConfig config;
  config.alignment = CloudEvalConfig::Alignment::kNone;
  config.voxel_m = 0.0;
  const auto r = evaluateClouds(gt, pred, config);
  EXPECT_NEAR(r.accuracy, 4.1 / 3.0, 1e-6);
  EXPECT_NEAR(r.completion, 0.05, 1e-6);
  EXPECT_NEAR(r.chamfer_l1, 0.5 * (4.1 / 3.0 + 0.05), 1e-6);
  EXPECT_NEAR(r.fscore_5cm, 0.4, 1e-9);
  EXPECT_NEAR(r.fscore_25cm, 0.8, 1e-9);
  EXPECT_NEAR(r.fscore_50cm, 0.8, 1e-9);
  EXPECT_EQ(r.points_gt, 2u);
  EXPECT_EQ(r.points_pred, 3u);
  EXPECT_EQ(r.alignment_method, "none");
}

TEST(CloudMetrics, VoxelDownsampleKeepsOneCentroidPerVoxel) {
  const auto cloud = cloudOf({{0.001f, 0.001f, 0.001f},
                              {0.011f, 0.003f, 0.005f},
                              {0.05f, 0.0f, 0.0f},
                              {-0.001f, 0.0f, 0.0f},
                              {NAN, 0.0f, 0.0f}});
  const auto down = voxelDownsample(cloud, 0.02);
  ASSERT_EQ(down.points.size(), 3u);  // [0,0.02)^3, the 0.04-0.06 voxel, and x < 0
  EXPECT_TRUE(down.points[0].isApprox(Eigen::Vector3f(0.006f, 0.002f, 0.003f), 1e-5f));
}

TEST(CloudMetrics, Sim3FromCorrespondencesRecoversTheTransform) {
  const auto gt = boxSurface(3000, 1);
  geometry::Sim3 S;
  S.scale = 0.4;
  S.R = Eigen::AngleAxisd(1.0, Eigen::Vector3d(1, -2, 0.5).normalized()).matrix();
  S.t = Eigen::Vector3d(3, -1, 2);
  PointCloud pred = gt;
  for (auto& p : pred.points) p = S.apply(p.cast<double>()).cast<float>();
  const auto r = evaluateClouds(gt, pred);
  EXPECT_EQ(r.alignment_method, "correspondences");
  EXPECT_NEAR(r.S_gt_pred.scale, 1.0 / 0.4, 1e-4);
  EXPECT_LT(r.chamfer_l1, 1e-3);  // voxel centroids shift by float rounding at cell borders
  EXPECT_NEAR(r.fscore_5cm, 1.0, 1e-12);
  CloudEvalConfig none;
  none.alignment = CloudEvalConfig::Alignment::kNone;
  EXPECT_GT(evaluateClouds(gt, pred, none).chamfer_l1, 0.5);
}

TEST(CloudMetrics, Sim3IcpAlignsCloudsOfDifferentSizes) {
  const auto gt = boxSurface(20000, 2);
  // About half the points (a hash, not every other one: the faces cycle with i), rotated 4 degrees,
  // shifted 6 cm, scaled 1.1 (as a chained estimate).
  geometry::Sim3 S;
  S.scale = 1.1;
  S.R = Eigen::AngleAxisd(4.0 * M_PI / 180.0, Eigen::Vector3d(0.3, 1, 0.2).normalized()).matrix();
  S.t = Eigen::Vector3d(0.06, -0.02, 0.03);
  PointCloud pred;
  for (std::size_t i = 0; i < gt.points.size(); ++i) {
    if (((i * 2654435761u) >> 13) & 1u) continue;
    pred.points.push_back(S.apply(gt.points[i].cast<double>()).cast<float>());
  }
  const auto r = evaluateClouds(gt, pred);
  EXPECT_EQ(r.alignment_method, "icp");
  EXPECT_NEAR(r.S_gt_pred.scale, 1.0 / 1.1, 0.01);
  EXPECT_LT(r.chamfer_l1, 0.01);
  EXPECT_GT(r.fscore_5cm, 0.99);
}

TEST(CloudMetrics, EmptyCloudThrows) {
  EXPECT_THROW(evaluateClouds(PointCloud{}, cloudOf({{0, 0, 0}})), Error);
  EXPECT_THROW(parseCloudAlignment("icp"), Error);
}

TEST(KdTree, MatchesBruteForce) {
  std::mt19937 rng(7);
  std::uniform_real_distribution<float> u(-1.0f, 1.0f);
  std::vector<Eigen::Vector3f> points(2000);
  for (auto& p : points) p = Eigen::Vector3f(u(rng), u(rng), u(rng));
  const internal::KdTree tree(points);
  for (int q = 0; q < 200; ++q) {
    const Eigen::Vector3f query(u(rng), u(rng), 2.0f * u(rng));
    float best = INFINITY;
    for (const auto& p : points) best = std::min(best, (p - query).squaredNorm());
    EXPECT_FLOAT_EQ(tree.nearest(query).second, best);
  }
}

}  // namespace
}  // namespace carve::eval
