#include "carve_ros/core/stream/network_window_engine.h"

#include <utility>

#include "carve_ros/core/common/error.h"

namespace carve::stream {

NetworkWindowEngine::NetworkWindowEngine(const engine::RunnerConfig& config) : runner_(config) {}

NetworkWindowEngine::NetworkWindowEngine(engine::Runner runner) : runner_(std::move(runner)) {}

engine::WindowPrediction NetworkWindowEngine::predict(const std::vector<Frame>& frames) {
  if (frames.empty()) throw Error("NetworkWindowEngine: expected at least one frame, got 0");
  std::vector<cv::Mat> images;
  images.reserve(frames.size());
  for (const Frame& f : frames) {
    if (f.rgb.empty()) {
      throw Error("NetworkWindowEngine: frame '" + f.name + "' (index " + std::to_string(f.index) +
                  ") has no image");
    }
    images.push_back(f.rgb);
  }
  engine::WindowPrediction prediction = runner_.run(images);
  if (prediction.engine_name.empty()) prediction.engine_name = runner_.engineName();
  return prediction;
}

std::string NetworkWindowEngine::name() const { return runner_.engineName(); }

void NetworkWindowEngine::cancel() { runner_.cancel(); }

void NetworkWindowEngine::clearCancel() { runner_.clearCancel(); }

}  // namespace carve::stream
