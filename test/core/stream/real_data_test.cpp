// The real-data proof: 300 frames of 7-Scenes redkitchen through the ground-truth
// engine (windows as the network reports them) and the whole streaming pipeline.

#include <cmath>
#include <cstdlib>
#include <iostream>
#include <memory>

#include <gtest/gtest.h>

#include "ate.h"
#include "carve_ros/core/dataset/dataset.h"
#include "carve_ros/core/eval/cloud_metrics.h"
#include "carve_ros/core/geometry/unprojection.h"
#include "carve_ros/core/stream/ground_truth_engine.h"
#include "carve_ros/core/stream/pipeline.h"
#include "test_support.h"

namespace carve::stream {
namespace {

struct RealRun {
  double ate_m = 0.0;
  double chamfer_m = 0.0;
  int windows = 0;
  int rejected = 0;
  std::size_t outputs = 0;
};

// Fused cloud vs the ground-truth cloud built on the same frames and pixel grid; aligned with
// Umeyama on those index correspondences (i.e. on the clouds themselves).
RealRun runRedkitchen(const std::filesystem::path& dir, const std::string& corrupt,
                      AlignMethod method = AlignMethod::kMedianScalePoints) {
  const auto dataset = dataset::openDataset("7scenes:" + dir.string());
  GroundTruthEngine::Config engine_config;
  std::optional<bool> sim3;
  engine_config.corruption = GroundTruthEngine::Corruption::parse(corrupt, &sim3);
  engine_config.random_sim3 = true;  // every window in its own random frame, noise or not
  GroundTruthEngine engine(engine_config);

  PipelineConfig config;
  config.keyframes.min_disparity_px = 0.0;  // the protocol: all 300 frames
  config.windows = {16, 4};
  config.alignment.method = method;
  config.output.resolution = DepthResolution::kOriginal;
  config.output.threshold_mode = ConfidenceThreshold::kAbsolute;
  config.output.confidence_threshold = 1.1;  // drops hole-filled pixels (conf floor 1.05)
  Pipeline pipeline(config, engine);

  RealRun run;
  std::vector<Eigen::Vector3d> est, gt;
  PointCloud cloud_pred, cloud_gt;
  const auto take = [&](const std::vector<WindowResult>& results) {
    for (const WindowResult& r : results) {
      if (r.window_id >= 0) ++run.windows;
      if (r.rejected) {
        ++run.rejected;
        std::cout << "window " << r.window_id << " rejected: " << r.reason << "\n";
      }
      for (const FrameOutput& o : r.frames) {
        const Frame truth = dataset->frame(static_cast<std::size_t>(o.index));
        est.push_back(o.T_W_C.translation());
        gt.push_back(truth.ground_truth.T_W_C->translation());
        const cv::Mat& d_gt = truth.ground_truth.depth_m;
        const geometry::PinholeCamera& cam_gt = *truth.ground_truth.camera;
        for (int y = 0; y < o.depth.rows; y += 16) {
          for (int x = 0; x < o.depth.cols; x += 16) {
            const float d = o.depth.at<float>(y, x);
            const float g = d_gt.at<float>(y, x);
            if (!o.mask.at<std::uint8_t>(y, x) || !geometry::validDepth(d) ||
                !geometry::validDepth(g)) {
              continue;
            }
            cloud_pred.points.push_back(
                (o.T_W_C * geometry::unprojectPixel(o.camera, x, y, d)).cast<float>());
            cloud_gt.points.push_back(
                (*truth.ground_truth.T_W_C * geometry::unprojectPixel(cam_gt, x, y, g))
                    .cast<float>());
          }
        }
        ++run.outputs;
      }
    }
  };
  for (std::size_t i = 0; i < dataset->size(); ++i) take(pipeline.push(dataset->frame(i)));
  take(pipeline.flush());
  run.ate_m = testing::ateRmse(est, gt, true);
  run.chamfer_m = eval::evaluateClouds(cloud_gt, cloud_pred).chamfer_l1;
  return run;
}

TEST(RealData, RedkitchenExactWindowsChainBelowOneMillimetre) {
  CARVE_REQUIRE_SHARED(dir, "data/7scenes_redkitchen");
  const RealRun run = runRedkitchen(dir, "");
  std::cout << "exact: ATE " << run.ate_m * 100 << " cm, Chamfer-L1 " << run.chamfer_m * 100
            << " cm, windows " << run.windows << ", outputs " << run.outputs << "\n";
  EXPECT_EQ(run.outputs, 300u);
  EXPECT_EQ(run.rejected, 0);
  EXPECT_LT(run.ate_m, 0.001);
  EXPECT_LT(run.chamfer_m, 0.005);
}

TEST(RealData, RedkitchenCorruptedWindowsChainWithinFourCentimetres) {
  CARVE_REQUIRE_SHARED(dir, "data/7scenes_redkitchen");
  double sum = 0.0;
  const int seeds[] = {1, 2, 3};
  for (const int seed : seeds) {
    const RealRun run =
        runRedkitchen(dir, "depth=0.02,trans=0.01,rot=0.5,fov=0.03,seed=" + std::to_string(seed));
    std::cout << "seed " << seed << ": ATE " << run.ate_m * 100 << " cm, Chamfer-L1 "
              << run.chamfer_m * 100 << " cm, windows " << run.windows << ", rejected "
              << run.rejected << "\n";
    EXPECT_EQ(run.outputs, 300u);
    EXPECT_LE(run.ate_m, 0.04) << "seed " << seed;
    EXPECT_LE(run.chamfer_m, 0.05) << "seed " << seed;
    sum += run.ate_m;
  }
  EXPECT_LE(sum / 3.0, 0.03);
}

// Informational (CARVE_COMPARE_ALIGN=1): the other alignment methods on the same protocol.
TEST(RealData, CompareAlignmentMethods) {
  CARVE_REQUIRE_SHARED(dir, "data/7scenes_redkitchen");
  if (!std::getenv("CARVE_COMPARE_ALIGN")) GTEST_SKIP() << "set CARVE_COMPARE_ALIGN=1 to run";
  for (const AlignMethod method : {AlignMethod::kMedianScalePoses, AlignMethod::kSim3UmeyamaIrls}) {
    for (const int seed : {1, 2, 3}) {
      const RealRun run = runRedkitchen(
          dir, "depth=0.02,trans=0.01,rot=0.5,fov=0.03,seed=" + std::to_string(seed), method);
      std::cout << alignMethodName(method) << " seed " << seed << ": ATE " << run.ate_m * 100
                << " cm, Chamfer-L1 " << run.chamfer_m * 100 << " cm, rejected " << run.rejected
                << "\n";
    }
  }
}

}  // namespace
}  // namespace carve::stream
