#include "carve_ros/core/engine/runner.h"

#include <cstring>

#include <ATen/ATen.h>

#include "carve_ros/core/engine/image_tensor.h"
#include "carve_ros/core/engine/preprocess.h"
#include "carve_ros/core/engine/runner_output.h"

namespace carve::engine {
namespace {

cv::Mat toMat(const at::Tensor& frame, int channels) {  // [h,w] or [h,w,c] float32 CPU
  const at::Tensor t = frame.contiguous();
  cv::Mat mat(static_cast<int>(t.size(0)), static_cast<int>(t.size(1)), CV_32FC(channels));
  std::memcpy(mat.data, t.data_ptr<float>(), t.numel() * sizeof(float));
  return mat;
}

}  // namespace

Runner::Runner(const RunnerConfig& config) : TensorRunner(config) {
  preprocess_.mode = preprocessModeFromString(config.mode);  // validated by TensorRunner
  preprocess_.target_size_px = modelConfig().img_size;
  preprocess_.patch_size_px = modelConfig().patch_size;
}

WindowPrediction Runner::run(const std::vector<cv::Mat>& rgb) {
  const std::vector<PreprocessedImage> images = preprocessImages(rgb, preprocess_);
  // The images stay where they are (frame.rgb below is the preprocessed input already) and
  // nothing here reads unprojected points.
  const RunnerOutput out =
      runTensors(imagesToTensor(images), DerivedOutputs{/*images=*/false,
                                                        /*unprojected_points=*/false});
  WindowPrediction prediction;
  prediction.engine_name = engineName();
  prediction.inference_ms = out.inference_ms;
  const int h = static_cast<int>(out.depth.size(1));
  const int w = static_cast<int>(out.depth.size(2));
  const at::Tensor extrinsic = out.extrinsic.to(at::kDouble);
  const at::Tensor intrinsic = out.intrinsic.to(at::kDouble);
  for (std::size_t s = 0; s < images.size(); ++s) {
    const auto i = static_cast<std::int64_t>(s);
    FramePrediction frame;
    frame.depth = toMat(out.depth[i].squeeze(-1), 1);
    frame.depth_conf = toMat(out.depth_conf[i], 1);
    if (out.world_points.defined()) {  // else the point head is off: left empty
      frame.world_points = toMat(out.world_points[i], 3);
      frame.world_points_conf = toMat(out.world_points_conf[i], 1);
    }
    const at::Tensor extrinsic_i = extrinsic[i];
    const auto e = extrinsic_i.accessor<double, 2>();
    for (int r = 0; r < 3; ++r) {
      for (int c = 0; c < 4; ++c) frame.T_C_W(r, c) = e[r][c];
    }
    const at::Tensor intrinsic_i = intrinsic[i];
    const auto k = intrinsic_i.accessor<double, 2>();
    frame.camera = geometry::PinholeCamera{k[0][0], k[1][1], k[0][2], k[1][2], w, h};
    frame.preprocess = images[s].info;
    frame.rgb = images[s].rgb;
    prediction.frames.push_back(std::move(frame));
  }
  return prediction;
}

}  // namespace carve::engine
