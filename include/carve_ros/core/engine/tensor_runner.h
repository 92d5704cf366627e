#pragma once

#include <memory>
#include <string>

#include "carve_ros/core/engine/model_config.h"
#include "carve_ros/core/engine/runner_config.h"

namespace at {
class Tensor;
}

namespace carve::engine {

struct RunnerOutput;  // runner_output.h (Torch)
class CancelToken;    // cancel_token.h

// What TensorRunner::runTensors() derives on top of the network's outputs: the input brought to
// the CPU as float32 (RunnerOutput::images) and the depth unprojected through the predicted
// cameras (RunnerOutput::unprojected_points). The fixture's expected.safetensors and the CLI
// have both; Runner::run() needs neither. false leaves the tensor undefined.
struct DerivedOutputs {
  bool images = true;
  bool unprojected_points = true;
};

// The network on tensors: loads the checkpoint once (strictly: every missing, unexpected or
// misshapen tensor is an error), then turns windows of preprocessed images into RunnerOutputs.
// Needs LibTorch only (no OpenCV), so it is what the LibTorch-only build (cmake/standalone_engine,
// scripts/gpu_check) offers; Runner (runner.h) adds images and per-frame cv::Mat outputs on top.
// Torch-free header. Not thread-safe: call runTensors() from one thread (LibTorch parallelises
// inside); only cancel() and clearCancel() may be called from others.
class TensorRunner {
 public:
  // Throws carve::Error for a bad config, an unavailable device (cuda without CUDA), fp16 on
  // CPU, or weights that do not fit the model.
  explicit TensorRunner(const RunnerConfig& config);
  TensorRunner(TensorRunner&&) noexcept;
  TensorRunner& operator=(TensorRunner&&) noexcept;
  ~TensorRunner();

  // Images [S,3,H,W] in [0,1] (any device), H and W multiples of the patch size. Include
  // runner_output.h to use the result. world_points / world_points_conf are undefined when
  // config().point_head is false.
  RunnerOutput runTensors(const at::Tensor& images, const DerivedOutputs& derived = {});

  // Abandon the forward in progress from any thread: runTensors() throws carve::Cancelled at the
  // next check point between blocks (cancel_token.h), and so does every later call until
  // clearCancel(). The model is unchanged, so the next forward after clearCancel() gives the
  // same result as if nothing had been cancelled.
  void cancel();
  void clearCancel();
  // The token the model checks (tests set a hook on it; see CancelToken::setHook).
  CancelToken& cancelToken();

  const RunnerConfig& config() const;
  const ModelConfig& modelConfig() const;  // from config().config, or the VGGT-1B defaults
  std::string engineName() const;          // "vggt" or "carve"
  std::string loadSummary() const;         // what loading the weights did (loaded / ignored counts)
  int threads() const;                     // CPU threads of each forward (RunnerConfig::threads)

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace carve::engine
