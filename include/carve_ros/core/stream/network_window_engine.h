#pragma once

#include <string>
#include <vector>

#include "carve_ros/core/engine/runner.h"
#include "carve_ros/core/stream/window_engine.h"

namespace carve::stream {

// The network as a WindowEngine: hands the frames' RGB to engine::Runner (Torch-free facade)
// and returns its WindowPrediction unchanged. Not thread-safe (the Runner is not): call
// predict() from the pipeline's worker thread only.
class NetworkWindowEngine : public WindowEngine {
 public:
  // Loads the weights; throws carve::Error as engine::Runner does.
  explicit NetworkWindowEngine(const engine::RunnerConfig& config);
  explicit NetworkWindowEngine(engine::Runner runner);

  // Throws carve::Error on an empty window or a frame without an image.
  engine::WindowPrediction predict(const std::vector<Frame>& frames) override;
  std::string name() const override;
  // Forwarded to engine::Runner: predict() throws carve::Cancelled between network blocks.
  void cancel() override;
  void clearCancel() override;

  engine::Runner& runner() { return runner_; }

 private:
  engine::Runner runner_;
};

}  // namespace carve::stream
