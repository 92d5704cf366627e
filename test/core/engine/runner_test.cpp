#include "carve_ros/core/engine/runner.h"

#include <gtest/gtest.h>

#include <ATen/Parallel.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <future>
#include <iostream>
#include <string>
#include <vector>

#include "carve_ros/core/common/error.h"
#include "carve_ros/core/engine/cancel_token.h"
#include "carve_ros/core/engine/cpu_runtime.h"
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
  EXPECT_NE(configError(config).find("dtype is 'int8'; valid: fp32, bf16, fp16"),
            std::string::npos);
  config.dtype = "fp32";
  config.device = "tpu";
  EXPECT_NE(configError(config).find("device is 'tpu'; valid: cpu, cuda, cuda:N"),
            std::string::npos);
  config.device = "cpu";
  config.mode = "stretch";
  EXPECT_NE(configError(config).find("mode is 'stretch'; valid: crop, pad"), std::string::npos);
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

std::vector<cv::Mat> fixtureImages(const std::filesystem::path& dir) {
  std::vector<cv::Mat> images;
  for (const char* name : {"000.png", "001.png", "002.png"}) {
    images.push_back(loadImageRgb((dir / "images" / name).string()));
  }
  return images;
}

Runner fixtureRunner(const std::filesystem::path& dir) {
  RunnerConfig config;
  config.weights = (dir / "weights.safetensors").string();
  config.config = (dir / "config.json").string();
  config.threads = 1;  // the same thread count for every forward: bit-identical outputs
  return Runner(config);
}

// ~threads is the forward's own: set on the calling thread for the forward and given back, never
// written into the process (a shared nodelet manager keeps its settings); 0 means every core.
TEST(Runner, ThreadsAreTheForwardsOwnAndComeBack) {
  CARVE_REQUIRE_SHARED(dir, "fixtures/vggt_tiny");
  const int before = at::get_num_threads();
  RunnerConfig config;
  config.weights = (dir / "weights.safetensors").string();
  config.config = (dir / "config.json").string();
  config.threads = before + 1;
  Runner runner(config);
  EXPECT_EQ(runner.threads(), before + 1);
  EXPECT_EQ(at::get_num_threads(), before);  // loading set nothing
  ASSERT_EQ(runner.run(fixtureImages(dir)).frames.size(), 3u);
  EXPECT_EQ(at::get_num_threads(), before);  // the forward gave its count back
  config.threads = 0;
  EXPECT_EQ(Runner(config).threads(), hardwareThreads());
}

// The check points of one forward of the tiny fixture (config.json): the start; 2 encoder and
// 4 + 4 aggregator blocks, each before and inside (before the MLP); 4 camera-head iterations,
// each before and inside its 2 trunk blocks; per DPT head (2): its chunk, 4 fusion blocks with 2
// inside each, and 2 output convolutions.
constexpr std::size_t kFixtureCheckPoints = 1 + 2 * 2 + 8 * 2 + 4 * (1 + 2) + 2 * (1 + 4 * 3 + 2);

double maxAbsDiff(const cv::Mat& a, const cv::Mat& b) { return cv::norm(a, b, cv::NORM_INF); }

double msSince(std::chrono::steady_clock::time_point start) {
  return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start)
      .count();
}

// Shutdown mid-window: another thread cancels while the forward is inside the aggregator. The
// forward stops at the very next check point (it runs none of the remaining blocks and heads)
// and throws carve::Cancelled; after clearCancel() the same runner gives the same output as
// before, and the reference's.
TEST(Runner, CancelFromAnotherThreadAbandonsTheForwardBetweenBlocks) {
  CARVE_REQUIRE_SHARED(dir, "fixtures/vggt_tiny");
  Runner runner = fixtureRunner(dir);
  const std::vector<cv::Mat> images = fixtureImages(dir);

  std::vector<std::string> stages;  // every check point of an uncancelled forward
  runner.cancelToken().setHook([&stages](const char* stage, int index) {
    stages.push_back(std::string(stage) + " " + std::to_string(index));
  });
  auto start = std::chrono::steady_clock::now();
  const WindowPrediction reference = runner.run(images);
  const double full_ms = msSince(start);
  // Every module checks the token: a module that lost it would show here.
  ASSERT_EQ(stages.size(), kFixtureCheckPoints);
  const std::string target = "aggregator global block 1";
  const auto target_at = std::find(stages.begin(), stages.end(), target) - stages.begin();
  // Well inside the forward: most blocks and both heads follow.
  ASSERT_LT(target_at, static_cast<std::ptrdiff_t>(kFixtureCheckPoints / 4));

  // The forward thread waits at `target` until this thread has cancelled: the cancel arrives
  // while the forward is in progress, deterministically.
  std::promise<void> reached, cancelled;
  std::shared_future<void> cancelled_future = cancelled.get_future().share();
  int checks = 0;
  runner.cancelToken().setHook([&](const char* stage, int index) {
    ++checks;
    if (std::string(stage) + " " + std::to_string(index) == target) {
      reached.set_value();
      cancelled_future.wait();
    }
  });
  auto forward = std::async(std::launch::async, [&runner, &images] { return runner.run(images); });
  reached.get_future().wait();
  runner.cancel();
  start = std::chrono::steady_clock::now();
  cancelled.set_value();
  try {
    forward.get();
    FAIL() << "expected carve::Cancelled";
  } catch (const Cancelled& e) {
    EXPECT_NE(std::string(e.what()).find("cancelled before " + target), std::string::npos)
        << e.what();
  }
  const double cancel_ms = msSince(start);
  EXPECT_EQ(checks, target_at + 1) << "the forward went on past the check point after cancel()";
  std::cout << "uncancelled forward " << full_ms << " ms; cancelled one returned " << cancel_ms
            << " ms after cancel(), at check point " << checks << " of " << stages.size() << "\n";

  // Cleared: the next forward runs to the end and gives what it gave before.
  runner.cancelToken().setHook(nullptr);
  runner.clearCancel();
  const WindowPrediction again = runner.run(images);
  ASSERT_EQ(again.frames.size(), reference.frames.size());
  for (std::size_t s = 0; s < again.frames.size(); ++s) {
    EXPECT_EQ(maxAbsDiff(again.frames[s].depth, reference.frames[s].depth), 0.0) << s;
    EXPECT_EQ(maxAbsDiff(again.frames[s].world_points, reference.frames[s].world_points), 0.0);
    EXPECT_EQ(maxAbsDiff(again.frames[s].depth_conf, reference.frames[s].depth_conf), 0.0);
    EXPECT_TRUE(again.frames[s].T_C_W.isApprox(reference.frames[s].T_C_W, 0.0)) << s;
  }
  // ... which is still the reference's (the fixture README's 1e-4).
  const auto expected = SafetensorsFile::open((dir / "expected.safetensors").string());
  const auto* depth = static_cast<const float*>(expected.tensor("depth").data);
  const int h = again.frames[0].depth.rows, w = again.frames[0].depth.cols;
  for (int s = 0; s < 3; ++s) {
    for (const auto& [y, x] : {std::pair{0, 0}, std::pair{200, 300}, std::pair{h - 1, w - 1}}) {
      EXPECT_NEAR(again.frames[s].depth.at<float>(y, x), depth[(s * h + y) * w + x], 1e-4);
    }
  }
}

// A cancel() that comes before the forward (the worker was told to stop while it picked up a
// window) is not lost: the forward throws at its first check, before any block, and so does
// every later one until clearCancel().
TEST(Runner, CancelBeforeTheForwardIsStickyUntilCleared) {
  CARVE_REQUIRE_SHARED(dir, "fixtures/vggt_tiny");
  Runner runner = fixtureRunner(dir);
  const std::vector<cv::Mat> images = fixtureImages(dir);
  int checks = 0;
  runner.cancelToken().setHook([&checks](const char*, int) { ++checks; });
  runner.cancel();
  for (int attempt = 0; attempt < 2; ++attempt) {
    checks = 0;
    EXPECT_THROW(runner.run(images), Cancelled);
    EXPECT_EQ(checks, 1);  // the check at the start of the forward only
  }
  runner.clearCancel();
  checks = 0;
  const WindowPrediction prediction = runner.run(images);
  EXPECT_EQ(prediction.frames.size(), 3u);
  EXPECT_EQ(checks, static_cast<int>(kFixtureCheckPoints));
}

// A moved Runner keeps its token: the model's own check points see the new owner's cancel().
TEST(Runner, CancelReachesTheModelOfAMovedRunner) {
  CARVE_REQUIRE_SHARED(dir, "fixtures/vggt_tiny");
  Runner moved = fixtureRunner(dir);
  Runner runner(std::move(moved));
  runner.cancelToken().setHook([&runner](const char* stage, int) {
    if (std::string(stage) == "encoder block") runner.cancel();
  });
  try {
    runner.run(fixtureImages(dir));
    FAIL() << "expected carve::Cancelled";
  } catch (const Cancelled& e) {
    EXPECT_NE(std::string(e.what()).find("before encoder block 0"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace carve::engine
