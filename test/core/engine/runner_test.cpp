#include "carve_ros/core/engine/runner.h"

#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>

#include "carve_ros/core/common/error.h"
#include "carve_ros/core/engine/preprocess.h"
#include "carve_ros/core/engine/safetensors.h"
#include "test_support.h"

namespace carve::engine {
namespace {

std::string configError(const RunnerConfig& config) {
  try {
    Runner runner(config);
  } catch (const Error& e) {
    return e.what();
  }
  return {};
}

TEST(Runner, ConfigValidation) {
  RunnerConfig config;
  EXPECT_NE(config.validate().find("weights"), std::string::npos);
  config.weights = "/nonexistent/model.safetensors";
  EXPECT_NE(config.validate().find("no such file"), std::string::npos);
  CARVE_REQUIRE_SHARED(dir, "fixtures/vggt_tiny");
  config.weights = (dir / "weights.safetensors").string();
  config.config = (dir / "config.json").string();
  EXPECT_EQ(config.validate(), "");
  config.dtype = "fp16";
  EXPECT_NE(configError(config).find("fp16 needs CUDA: LibTorch's CPU GEMM has no half"),
            std::string::npos);
  config.dtype = "int8";
  EXPECT_NE(configError(config).find("'int8' is unknown"), std::string::npos);
  config.dtype = "fp32";
  config.device = "tpu";
  EXPECT_NE(configError(config).find("'tpu' is unknown"), std::string::npos);
  config.device = "cpu";
  config.mode = "stretch";
  EXPECT_NE(configError(config).find("crop or pad"), std::string::npos);
}

TEST(Runner, CudaUnavailableIsAClearError) {
  CARVE_REQUIRE_SHARED(dir, "fixtures/vggt_tiny");
  RunnerConfig config;
  config.weights = (dir / "weights.safetensors").string();
  config.config = (dir / "config.json").string();
  config.device = "cuda";
  const std::string error = configError(config);
  if (error.empty()) GTEST_SKIP() << "SKIPPED: CUDA is available here";
  EXPECT_NE(error.find("CUDA is not available"), std::string::npos) << error;
}

TEST(Runner, WrongWeightsListProblems) {
  CARVE_REQUIRE_SHARED(dir, "fixtures/vggt_tiny");
  RunnerConfig config;
  config.weights = (dir / "inputs.safetensors").string();  // not a model
  config.config = (dir / "config.json").string();
  const std::string error = configError(config);
  EXPECT_NE(error.find("missing from the checkpoint"), std::string::npos) << error;
  EXPECT_NE(error.find("unexpected in the checkpoint:\n    images"), std::string::npos) << error;
}

// The facade on the fixture: per-frame maps, cameras and preprocessing metadata agree with the
// reference outputs.
TEST(Runner, RunsFixtureWindow) {
  CARVE_REQUIRE_SHARED(dir, "fixtures/vggt_tiny");
  RunnerConfig config;
  config.weights = (dir / "weights.safetensors").string();
  config.config = (dir / "config.json").string();
  config.threads = 1;
  Runner runner(config);
  EXPECT_EQ(runner.threads(), 1);
  EXPECT_EQ(runner.engineName(), "vggt");
  EXPECT_NE(runner.loadSummary().find("loaded 347 tensors"), std::string::npos);
  std::vector<cv::Mat> images;
  for (const char* name : {"000.png", "001.png", "002.png"}) {
    images.push_back(loadImageRgb((dir / "images" / name).string()));
  }
  const WindowPrediction prediction = runner.run(images);
  ASSERT_EQ(prediction.frames.size(), 3u);
  EXPECT_GT(prediction.inference_ms, 0.0);
  const auto expected = SafetensorsFile::open((dir / "expected.safetensors").string());
  const auto* depth = static_cast<const float*>(expected.tensor("depth").data);
  const auto* points = static_cast<const float*>(expected.tensor("world_points").data);
  const auto* extrinsic = static_cast<const float*>(expected.tensor("extrinsic").data);
  const auto* intrinsic = static_cast<const float*>(expected.tensor("intrinsic").data);
  const int h = 392, w = 518;
  for (int s = 0; s < 3; ++s) {
    const FramePrediction& frame = prediction.frames[s];
    ASSERT_EQ(frame.depth.type(), CV_32FC1);
    ASSERT_EQ(frame.depth.size(), cv::Size(w, h));
    ASSERT_EQ(frame.world_points.type(), CV_32FC3);
    ASSERT_EQ(frame.depth_conf.size(), cv::Size(w, h));
    ASSERT_EQ(frame.world_points_conf.size(), cv::Size(w, h));
    ASSERT_EQ(frame.rgb.type(), CV_8UC3);
    ASSERT_EQ(frame.rgb.size(), cv::Size(w, h));
    for (const auto& [y, x] : {std::pair{0, 0}, std::pair{200, 300}, std::pair{391, 517}}) {
      EXPECT_NEAR(frame.depth.at<float>(y, x), depth[(s * h + y) * w + x], 1e-4);
      EXPECT_NEAR(frame.world_points.at<cv::Vec3f>(y, x)[2], points[((s * h + y) * w + x) * 3 + 2],
                  1e-4);
    }
    for (int r = 0; r < 3; ++r) {
      for (int c = 0; c < 4; ++c) {
        EXPECT_NEAR(frame.T_C_W(r, c), extrinsic[s * 12 + r * 4 + c], 1e-4);
      }
    }
    EXPECT_NEAR(frame.camera.fx, intrinsic[s * 9 + 0], 1e-2);
    EXPECT_NEAR(frame.camera.fy, intrinsic[s * 9 + 4], 1e-2);
    EXPECT_DOUBLE_EQ(frame.camera.cx, 259.0);
    EXPECT_DOUBLE_EQ(frame.camera.cy, 196.0);
    EXPECT_EQ(frame.camera.width, w);
    EXPECT_EQ(frame.camera.height, h);
    EXPECT_EQ(frame.preprocess.original_width, 640);
    EXPECT_EQ(frame.preprocess.original_height, 480);
    EXPECT_EQ(frame.preprocess.network_width, w);
    EXPECT_EQ(frame.preprocess.network_height, h);
  }
}

}  // namespace
}  // namespace carve::engine
