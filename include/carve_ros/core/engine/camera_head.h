#pragma once

#include <vector>

#include <torch/nn/module.h>
#include <torch/nn/modules/container/modulelist.h>
#include <torch/nn/modules/container/sequential.h>
#include <torch/nn/modules/linear.h>
#include <torch/nn/modules/normalization.h>
#include <torch/nn/pimpl.h>

#include "carve_ros/core/engine/cancel_token.h"
#include "carve_ros/core/engine/model_config.h"
#include "carve_ros/core/engine/transformer_block.h"

namespace carve::engine {

// VGGT's camera head: the camera token of each frame (last aggregator layer) is refined over
// `iterations` steps; each step modulates the normalised tokens with adaLN from the current pose
// estimate, runs the trunk (attention across frames) and adds a delta. Output per frame:
// [t (3), quaternion XYZW (4), fov_v, fov_h (ReLU)].
class CameraHeadImpl : public torch::nn::Module {
 public:
  explicit CameraHeadImpl(const CameraHeadConfig& config);

  // last_layer [S,P,2C] (float32) -> pose encodings of every iteration, each [S,9].
  std::vector<torch::Tensor> forward(const torch::Tensor& last_layer);

  // Checked before every iteration and inside the trunk's blocks (null: never cancelled); see
  // cancel_token.h.
  void setCancelToken(const CancelToken* token);

  torch::nn::ModuleList trunk_list{nullptr};
  std::vector<Block> trunk;
  torch::nn::LayerNorm token_norm{nullptr}, trunk_norm{nullptr}, adaln_norm{nullptr};
  torch::Tensor empty_pose_tokens;
  torch::nn::Linear embed_pose{nullptr};
  torch::nn::Sequential poseLN_modulation{nullptr};  // SiLU, Linear(dim, 3 dim)
  Mlp pose_branch{nullptr};

 private:
  CameraHeadConfig config_;
  torch::nn::Linear modulation_{nullptr};  // poseLN_modulation's Linear (not registered twice)
  const CancelToken* cancel_ = nullptr;
};
TORCH_MODULE(CameraHead);

}  // namespace carve::engine
