#pragma once

#include <memory>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include "carve_ros/core/engine/window_prediction.h"

namespace at {
class Tensor;
}

namespace carve::engine {

struct RunnerOutput;  // runner_output.h (Torch)

struct RunnerConfig {
  std::string weights;           // model.safetensors (required)
  std::string config;            // config.json; "" = VGGT-1B defaults
  std::string key_mapping;       // optional JSON key mapping (weights.h documents the format)
  std::string device = "cpu";    // cpu | cuda | cuda:N
  std::string dtype = "fp32";    // backbone precision: fp32 | bf16 | fp16 (CUDA only); heads fp32
  int threads = 0;               // CPU threads for LibTorch; 0 = all cores
  std::string mode = "crop";     // preprocessing: crop | pad
  std::string validate() const;  // empty = ok; checks names and that the files exist
};

// The network behind a Torch-free facade: the streaming layer, the ROS nodelet and the CLI use
// this. Loads the checkpoint once (strictly: every missing, unexpected or misshapen tensor is
// an error), then turns windows of frames into WindowPredictions. Not thread-safe: call run()
// from one thread (LibTorch parallelises inside).
class Runner {
 public:
  // Throws carve::Error for a bad config, an unavailable device (cuda without CUDA), fp16 on
  // CPU, or weights that do not fit the model.
  explicit Runner(const RunnerConfig& config);
  Runner(Runner&&) noexcept;
  Runner& operator=(Runner&&) noexcept;
  ~Runner();

  // Frames in window order, each CV_8UC3 RGB, CV_8UC4 RGBA, CV_8UC1 or CV_16UC1 grey (see
  // preprocess.h), any size: preprocessed as the reference does, run, decoded. Maps are at the
  // network's output resolution (CARVE: highres_scale x the network input).
  WindowPrediction run(const std::vector<cv::Mat>& rgb);

  // Torch-level entry for tools and tests: images [S,3,H,W] in [0,1] (any device), H and W
  // multiples of the patch size. Include runner_output.h to use the result.
  RunnerOutput runTensors(const at::Tensor& images);

  const RunnerConfig& config() const;
  std::string engineName() const;   // "vggt" or "carve"
  std::string loadSummary() const;  // what loading the weights did (loaded / ignored counts)
  int threads() const;              // LibTorch's intra-op thread count in force

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace carve::engine
