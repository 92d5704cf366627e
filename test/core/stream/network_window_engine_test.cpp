#include "carve_ros/core/stream/network_window_engine.h"

#include <gtest/gtest.h>

#include <chrono>
#include <future>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "carve_ros/core/common/error.h"
#include "carve_ros/core/engine/cancel_token.h"
#include "carve_ros/core/stream/pipeline.h"
#include "test_support.h"

namespace carve::stream {
namespace {

std::vector<Frame> fixtureFrames(const std::filesystem::path& dir) {
  std::vector<Frame> frames;
  for (int i = 0; i < 3; ++i) {
    Frame f;
    f.index = i;
    f.stamp_ns = i * 100'000'000LL;
    f.name = "vggt_tiny/" + std::to_string(i);
    const cv::Mat bgr = cv::imread((dir / "images" / ("00" + std::to_string(i) + ".png")).string());
    cv::cvtColor(bgr, f.rgb, cv::COLOR_BGR2RGB);
    frames.push_back(f);
  }
  return frames;
}

engine::RunnerConfig tinyConfig(const std::filesystem::path& dir) {
  engine::RunnerConfig config;
  config.weights = (dir / "weights.safetensors").string();
  config.config = (dir / "config.json").string();
  return config;
}

// The tiny random-weight network: checks the adapter's plumbing, not prediction quality.
TEST(NetworkWindowEngine, RunsTheTinyNetworkThroughThePipeline) {
  CARVE_REQUIRE_SHARED(dir, "fixtures/vggt_tiny");
  NetworkWindowEngine engine(tinyConfig(dir));
  EXPECT_EQ(engine.name(), "vggt");
  const std::vector<Frame> frames = fixtureFrames(dir);
  const engine::WindowPrediction pred = engine.predict(frames);
  ASSERT_EQ(pred.frames.size(), 3u);
  for (const auto& f : pred.frames) {
    EXPECT_EQ(f.depth.type(), CV_32FC1);
    EXPECT_EQ(f.depth.size(), f.depth_conf.size());
    // Random weights give a meaningless (possibly degenerate) FoV: only the size is checked.
    EXPECT_EQ(f.camera.width, f.depth.cols);
    EXPECT_EQ(f.camera.height, f.depth.rows);
    EXPECT_GT(f.preprocess.original_width, 0);
  }
  EXPECT_THROW(engine.predict({}), Error);
  Frame empty;
  EXPECT_THROW(engine.predict({empty}), Error);

  // Windows of 2 sharing 1. Random weights may predict a degenerate camera: then the pipeline
  // must reject the window with a reason instead of emitting garbage.
  PipelineConfig config;
  config.keyframes.min_disparity_px = 0.0;
  config.windows = {2, 1};
  Pipeline pipeline(config, engine);
  std::vector<WindowResult> results;
  for (const Frame& f : frames) {
    for (auto& r : pipeline.push(f)) results.push_back(std::move(r));
  }
  for (auto& r : pipeline.flush()) results.push_back(std::move(r));
  ASSERT_GE(results.size(), 2u);
  for (const WindowResult& r : results) {
    EXPECT_EQ(r.engine_name, "vggt");
    if (r.rejected) {
      EXPECT_FALSE(r.reason.empty());
      EXPECT_TRUE(r.frames.empty());
    } else {
      EXPECT_FALSE(r.frames.empty());
    }
  }
  const PipelineStats stats = pipeline.stats();
  EXPECT_EQ(stats.windows, results.size());
}

// WindowEngine::cancel() from another thread while predict() is inside the network: predict()
// throws carve::Cancelled at the next check point, and after clearCancel() the engine predicts
// exactly what it predicted before.
TEST(NetworkWindowEngine, CancelFromAnotherThreadAbandonsThePrediction) {
  CARVE_REQUIRE_SHARED(dir, "fixtures/vggt_tiny");
  engine::RunnerConfig config = tinyConfig(dir);
  config.threads = 1;
  NetworkWindowEngine network(config);
  WindowEngine& engine = network;
  const std::vector<Frame> frames = fixtureFrames(dir);
  const engine::WindowPrediction reference = engine.predict(frames);

  std::promise<void> reached, cancelled;
  std::shared_future<void> cancelled_future = cancelled.get_future().share();
  bool after_cancel = false;
  network.runner().cancelToken().setHook([&](const char* stage, int index) {
    if (std::string(stage) == "aggregator frame block" && index == 2) {
      reached.set_value();
      cancelled_future.wait();
    } else if (cancelled_future.wait_for(std::chrono::seconds(0)) == std::future_status::ready) {
      after_cancel = true;  // a check point past the one where the cancel arrived
    }
  });
  auto forward = std::async(std::launch::async, [&] { return engine.predict(frames); });
  reached.get_future().wait();
  engine.cancel();
  cancelled.set_value();
  EXPECT_THROW(forward.get(), Cancelled);
  EXPECT_FALSE(after_cancel);

  network.runner().cancelToken().setHook(nullptr);
  engine.clearCancel();
  const engine::WindowPrediction again = engine.predict(frames);
  ASSERT_EQ(again.frames.size(), reference.frames.size());
  for (std::size_t i = 0; i < again.frames.size(); ++i) {
    EXPECT_EQ(cv::norm(again.frames[i].depth, reference.frames[i].depth, cv::NORM_INF), 0.0);
    EXPECT_TRUE(again.frames[i].T_C_W.isApprox(reference.frames[i].T_C_W, 0.0));
  }
}

}  // namespace
}  // namespace carve::stream
