#pragma once

#include "carve_ros/core/engine/runner_config.h"
#include "carve_ros/core/engine/tensor_runner.h"

#include <vector>

#include <opencv2/core.hpp>

#include "carve_ros/core/engine/preprocess_config.h"
#include "carve_ros/core/engine/window_prediction.h"

namespace carve::engine {

// The network behind a Torch-free facade: the streaming layer, the ROS nodelet and the CLI use
// this. A TensorRunner (loading, runTensors(), cancel(), ...: tensor_runner.h) that also takes
// images: run() preprocesses them as the reference does and returns per-frame cv::Mat maps.
// Not thread-safe: call run() from one thread; only cancel() and clearCancel() may be called
// from others.
class Runner : public TensorRunner {
 public:
  // Throws carve::Error as TensorRunner does.
  explicit Runner(const RunnerConfig& config);

  // Frames in window order, each CV_8UC3 RGB, CV_8UC4 RGBA, CV_8UC1 or CV_16UC1 grey (see
  // preprocess.h), any size: preprocessed as the reference does, run, decoded. Maps are at the
  // network's output resolution (CARVE: highres_scale x the network input).
  WindowPrediction run(const std::vector<cv::Mat>& rgb);

 private:
  PreprocessConfig preprocess_;  // config().mode at the model's img_size and patch_size
};

}  // namespace carve::engine
