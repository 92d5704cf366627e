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
class CancelToken;    // cancel_token.h

struct RunnerConfig {
  std::string weights;         // model.safetensors (required)
  std::string config;          // config.json; "" = VGGT-1B defaults
  std::string key_mapping;     // optional JSON key mapping (weights.h documents the format)
  std::string device = "cpu";  // cpu | cuda | cuda:N (engine_settings.h)
  std::string dtype = "fp32";  // backbone precision: fp32 | bf16 | fp16 (CUDA only); heads fp32
  std::string mode = "crop";   // preprocessing: crop | pad
  // Process-wide CPU settings, applied when the Runner loads (cpu_runtime.h says why they are
  // opt-in): threads > 0 sets LibTorch's and OpenBLAS's thread counts, 0 leaves the process's;
  // tune_allocator keeps freed memory in glibc's heap (faster forwards, never returned).
  int threads = 0;
  bool tune_allocator = false;

  std::string validate() const;  // empty = ok; checks names and that the files exist
  // For a program that owns its process (the CLI tools): threads 0 becomes every core and the
  // allocator is tuned, as the tools always ran. Not for a shared nodelet manager.
  void useWholeProcess();
};

// The network behind a Torch-free facade: the streaming layer, the ROS nodelet and the CLI use
// this. Loads the checkpoint once (strictly: every missing, unexpected or misshapen tensor is
// an error), then turns windows of frames into WindowPredictions. Not thread-safe: call run()
// from one thread (LibTorch parallelises inside); only cancel() and clearCancel() may be called
// from others.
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

  // Abandon the forward in progress from any thread: run()/runTensors() throw carve::Cancelled
  // at the next check point between blocks (cancel_token.h), and so does every later call until
  // clearCancel(). The model is unchanged, so the next forward after clearCancel() gives the
  // same result as if nothing had been cancelled.
  void cancel();
  void clearCancel();
  // The token the model checks (tests set a hook on it; see CancelToken::setHook).
  CancelToken& cancelToken();

  const RunnerConfig& config() const;
  std::string engineName() const;   // "vggt" or "carve"
  std::string loadSummary() const;  // what loading the weights did (loaded / ignored counts)
  int threads() const;              // LibTorch's intra-op thread count in force

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace carve::engine
