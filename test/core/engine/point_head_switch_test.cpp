// RunnerConfig::point_head / VggtImpl::setPointHeadEnabled: skipping the point head changes
// nothing but world_points (left empty), and the streaming layer still produces outputs without
// them (the consistency check is skipped).
#include <gtest/gtest.h>

#include <ATen/ATen.h>

#include <memory>
#include <string>
#include <vector>

#include "carve_ros/core/engine/cancel_token.h"
#include "carve_ros/core/engine/preprocess.h"
#include "carve_ros/core/engine/runner.h"
#include "carve_ros/core/engine/runner_output.h"
#include "test_support.h"
#include "vggt_test_util.h"
#ifdef CARVE_ENGINE_TEST_WITH_STREAM  // module.cmake: carve_stream is part of this build
#include "carve_ros/core/stream/calibration.h"
#include "carve_ros/core/stream/engine_factory.h"
#include "carve_ros/core/stream/pipeline.h"
#endif

namespace carve::engine {
namespace {

RunnerConfig fixtureConfig(const std::filesystem::path& dir, bool point_head) {
  RunnerConfig config;
  config.weights = (dir / "weights.safetensors").string();
  config.config = (dir / "config.json").string();
  config.threads = 1;  // the same thread count for every forward: bit-identical outputs
  config.point_head = point_head;
  return config;
}

std::vector<cv::Mat> fixtureImages(const std::filesystem::path& dir) {
  std::vector<cv::Mat> images;
  for (const char* name : {"000.png", "001.png", "002.png"}) {
    images.push_back(loadImageRgb((dir / "images" / name).string()));
  }
  return images;
}

double maxAbsDiff(const cv::Mat& a, const cv::Mat& b) { return cv::norm(a, b, cv::NORM_INF); }

TEST(PointHeadSwitch, ModelWithoutThePointHeadGivesTheSameDepthAndPoseExactly) {
  CARVE_REQUIRE_SHARED(dir, "fixtures/vggt_tiny/weights.safetensors");
  const auto fixture = dir.parent_path();
  at::set_num_threads(1);
  Vggt model = test::loadFixtureModel(fixture);
  const at::Tensor images = test::fixtureTensor(fixture / "inputs.safetensors", "images");
  EXPECT_TRUE(model->pointHeadEnabled());
  const VggtOutput full = model->forward(images);
  ASSERT_TRUE(full.world_points.defined());
  model->setPointHeadEnabled(false);
  EXPECT_FALSE(model->pointHeadEnabled());
  const VggtOutput depth_only = model->forward(images);
  EXPECT_FALSE(depth_only.world_points.defined());
  EXPECT_FALSE(depth_only.world_points_conf.defined());
  EXPECT_TRUE(at::equal(depth_only.pose_enc, full.pose_enc));
  EXPECT_TRUE(at::equal(depth_only.depth, full.depth));
  EXPECT_TRUE(at::equal(depth_only.depth_conf, full.depth_conf));
  // Back on: the points are those of the first forward.
  model->setPointHeadEnabled(true);
  const VggtOutput again = model->forward(images);
  EXPECT_TRUE(at::equal(again.world_points, full.world_points));
  EXPECT_TRUE(at::equal(again.world_points_conf, full.world_points_conf));
}

// Through the runner: the same frames, cameras and depth bit for bit; no points; the point
// head's check points (its chunk, 4 fusion blocks with 2 inside each, 2 output convolutions)
// are not visited; runTensors() leaves the point tensors undefined and named() lists the rest.
TEST(PointHeadSwitch, RunnerWithoutThePointHeadLeavesOnlyThePointsOut) {
  CARVE_REQUIRE_SHARED(dir, "fixtures/vggt_tiny");
  Runner full(fixtureConfig(dir, true));
  Runner depth_only(fixtureConfig(dir, false));
  EXPECT_TRUE(full.config().point_head);
  EXPECT_FALSE(depth_only.config().point_head);
  const std::vector<cv::Mat> images = fixtureImages(dir);
  int full_checks = 0, depth_only_checks = 0;
  full.cancelToken().setHook([&full_checks](const char*, int) { ++full_checks; });
  depth_only.cancelToken().setHook([&depth_only_checks](const char*, int) { ++depth_only_checks; });
  const WindowPrediction a = full.run(images);
  const WindowPrediction b = depth_only.run(images);
  EXPECT_EQ(full_checks - depth_only_checks, 1 + 4 * 3 + 2);
  EXPECT_EQ(b.engine_name, a.engine_name);
  ASSERT_EQ(b.frames.size(), a.frames.size());
  ASSERT_EQ(a.frames.size(), 3u);
  for (std::size_t s = 0; s < a.frames.size(); ++s) {
    const FramePrediction& fa = a.frames[s];
    const FramePrediction& fb = b.frames[s];
    ASSERT_FALSE(fa.world_points.empty());
    EXPECT_TRUE(fb.world_points.empty()) << s;
    EXPECT_TRUE(fb.world_points_conf.empty()) << s;
    ASSERT_EQ(fb.depth.size(), fa.depth.size());
    EXPECT_EQ(maxAbsDiff(fb.depth, fa.depth), 0.0) << s;
    EXPECT_EQ(maxAbsDiff(fb.depth_conf, fa.depth_conf), 0.0) << s;
    EXPECT_EQ(maxAbsDiff(fb.rgb, fa.rgb), 0.0) << s;
    EXPECT_TRUE(fb.T_C_W.isApprox(fa.T_C_W, 0.0)) << s;
    EXPECT_EQ(fb.camera.fx, fa.camera.fx);
    EXPECT_EQ(fb.camera.fy, fa.camera.fy);
    EXPECT_EQ(fb.camera.cx, fa.camera.cx);
    EXPECT_EQ(fb.camera.width, fa.camera.width);
    EXPECT_EQ(fb.preprocess.network_width, fa.preprocess.network_width);
  }

  const at::Tensor input = test::fixtureTensor(dir / "inputs.safetensors", "images");
  const RunnerOutput tensors = depth_only.runTensors(input);
  EXPECT_FALSE(tensors.world_points.defined());
  EXPECT_FALSE(tensors.world_points_conf.defined());
  ASSERT_TRUE(tensors.unprojected_points.defined());  // from the depth: still derived
  ASSERT_TRUE(tensors.images.defined());
  std::vector<std::string> names;
  for (const NamedTensor& t : tensors.named()) names.push_back(t.name);
  EXPECT_EQ(names, (std::vector<std::string>{"pose_enc", "depth", "depth_conf", "extrinsic",
                                             "intrinsic", "unprojected_points", "images"}));
  const RunnerOutput lean = full.runTensors(input, DerivedOutputs{false, false});
  EXPECT_FALSE(lean.images.defined());
  EXPECT_FALSE(lean.unprojected_points.defined());
  EXPECT_TRUE(lean.world_points.defined());
  EXPECT_TRUE(at::equal(lean.depth, tensors.depth));
  EXPECT_TRUE(at::equal(lean.extrinsic, tensors.extrinsic));
  EXPECT_EQ(lean.named().size(), 7u);
}

#ifdef CARVE_ENGINE_TEST_WITH_STREAM
carve::Frame fixtureFrame(const cv::Mat& rgb, int i) {
  carve::Frame f;
  f.index = i;
  f.stamp_ns = i * 100'000'000LL;
  f.name = "vggt_tiny/" + std::to_string(i);
  f.rgb = rgb;
  // A plausible calibration of the 640x480 source: the calibrated path re-expresses the points.
  f.calibration = geometry::PinholeCamera{500.0, 500.0, 320.0, 240.0, 640, 480};
  return f;
}

// The tiny network's random weights predict no usable camera (the pipeline rejects such a
// window before any output): this keeps the network's depth, confidence and points (or their
// absence) and puts in a valid camera, and poses one small step apart along x.
class ValidCameras : public stream::WindowEngine {
 public:
  explicit ValidCameras(std::unique_ptr<stream::WindowEngine> network)
      : network_(std::move(network)) {}
  WindowPrediction predict(const std::vector<carve::Frame>& frames) override {
    WindowPrediction p = network_->predict(frames);
    for (std::size_t i = 0; i < p.frames.size(); ++i) {
      FramePrediction& f = p.frames[i];
      f.camera = geometry::PinholeCamera{
          400.0, 400.0, f.depth.cols / 2.0, f.depth.rows / 2.0, f.depth.cols, f.depth.rows};
      f.T_C_W.setZero();
      f.T_C_W.leftCols<3>().setIdentity();
      f.T_C_W(0, 3) = -0.05 * static_cast<double>(i);
    }
    return p;
  }
  std::string name() const override { return network_->name(); }

 private:
  std::unique_ptr<stream::WindowEngine> network_;
};

// The streaming layer without points, as a pipeline with use_consistency false runs it
// (EngineSpec::point_head false): windows still produce outputs, through calibration too, with
// the consistency check skipped (every pixel consistent, consistent_fraction 1), and they are
// the full network's outputs with use_consistency false: the same windows, the same depth.
TEST(PointHeadSwitch, PipelineWithoutThePointHeadStillProducesOutputs) {
  CARVE_REQUIRE_SHARED(dir, "fixtures/vggt_tiny");
  const auto runPipeline = [&dir](bool point_head) {
    stream::EngineSpec spec;
    spec.weights = (dir / "weights.safetensors").string();
    spec.config = (dir / "config.json").string();
    spec.threads = 1;
    spec.point_head = point_head;
    EXPECT_EQ(spec.validate(), "");
    ValidCameras engine(stream::makeWindowEngine(spec));
    stream::PipelineConfig config;
    config.keyframes.min_disparity_px = 0.0;
    config.windows = {2, 1};
    config.output.use_consistency = false;
    config.intrinsics.mode = stream::IntrinsicsMode::kCalibrated;
    stream::Pipeline pipeline(config, engine);
    std::vector<stream::WindowResult> results;
    const std::vector<cv::Mat> images = fixtureImages(dir);
    for (int i = 0; i < static_cast<int>(images.size()); ++i) {
      for (auto& r : pipeline.push(fixtureFrame(images[i], i))) results.push_back(std::move(r));
    }
    for (auto& r : pipeline.flush()) results.push_back(std::move(r));
    return results;
  };
  const std::vector<stream::WindowResult> full = runPipeline(true);
  const std::vector<stream::WindowResult> depth_only = runPipeline(false);
  ASSERT_EQ(depth_only.size(), full.size());
  std::size_t outputs = 0;
  for (std::size_t w = 0; w < full.size(); ++w) {
    EXPECT_EQ(depth_only[w].rejected, full[w].rejected) << depth_only[w].reason;
    ASSERT_EQ(depth_only[w].frames.size(), full[w].frames.size()) << w;
    for (std::size_t f = 0; f < full[w].frames.size(); ++f) {
      const stream::FrameOutput& a = full[w].frames[f];
      const stream::FrameOutput& b = depth_only[w].frames[f];
      ++outputs;
      EXPECT_TRUE(b.calibrated);
      EXPECT_EQ(b.consistent_fraction, 1.0);
      ASSERT_FALSE(b.consistency.empty());
      EXPECT_EQ(cv::countNonZero(b.consistency), b.consistency.rows * b.consistency.cols);
      ASSERT_FALSE(b.depth.empty());
      ASSERT_EQ(b.depth.size(), a.depth.size());
      // NaN-aware equality: invalid or masked pixels are NaN in both.
      const cv::Mat a_nan = a.depth != a.depth, b_nan = b.depth != b.depth;
      EXPECT_EQ(cv::countNonZero(a_nan != b_nan), 0);
      EXPECT_LT(cv::countNonZero(b_nan), b.depth.rows * b.depth.cols);
      cv::Mat a0 = a.depth.clone(), b0 = b.depth.clone();
      a0.setTo(0.0f, a_nan);
      b0.setTo(0.0f, b_nan);
      EXPECT_EQ(maxAbsDiff(a0, b0), 0.0) << w << " " << f;
    }
  }
  EXPECT_GT(outputs, 0u) << "no window was accepted: the test sees nothing";
}
#endif

}  // namespace
}  // namespace carve::engine
