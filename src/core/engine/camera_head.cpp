#include "carve_ros/core/engine/camera_head.h"

#include <torch/nn/modules/activation.h>

#include "carve_ros/core/engine/cpu_gemm.h"

namespace carve::engine {
namespace {
constexpr int64_t kPoseDim = 9;  // absT_quaR_FoV
}

CameraHeadImpl::CameraHeadImpl(const CameraHeadConfig& config) : config_(config) {
  const int64_t dim = config.dim_in;
  BlockOptions options;
  options.dim = dim;
  options.num_heads = config.num_heads;
  options.mlp_ratio = config.mlp_ratio;
  options.layerscale = true;
  trunk_list = register_module("trunk", torch::nn::ModuleList());
  for (int i = 0; i < config.trunk_depth; ++i) {
    trunk.push_back(Block(options));
    trunk_list->push_back(trunk.back());
  }
  token_norm =
      register_module("token_norm", torch::nn::LayerNorm(torch::nn::LayerNormOptions({dim})));
  trunk_norm =
      register_module("trunk_norm", torch::nn::LayerNorm(torch::nn::LayerNormOptions({dim})));
  empty_pose_tokens = register_parameter("empty_pose_tokens", torch::zeros({1, 1, kPoseDim}));
  embed_pose = register_module("embed_pose", torch::nn::Linear(kPoseDim, dim));
  poseLN_modulation =
      register_module("poseLN_modulation",
                      torch::nn::Sequential(torch::nn::SiLU(), torch::nn::Linear(dim, 3 * dim)));
  modulation_ = torch::nn::Linear(poseLN_modulation->ptr<torch::nn::LinearImpl>(1));
  adaln_norm = register_module(
      "adaln_norm",
      torch::nn::LayerNorm(torch::nn::LayerNormOptions({dim}).elementwise_affine(false).eps(1e-6)));
  pose_branch = register_module("pose_branch", Mlp(dim, dim / 2, kPoseDim));
}

void CameraHeadImpl::setCancelToken(const CancelToken* token) {
  cancel_ = token;
  for (auto& block : trunk) block->setCancelToken(token);
}

std::vector<torch::Tensor> CameraHeadImpl::forward(const torch::Tensor& last_layer) {
  const int64_t frames = last_layer.size(0);
  // The trunk attends across the frames of the window: [1,S,C].
  const torch::Tensor tokens = token_norm->forward(last_layer.select(1, 0)).unsqueeze(0);
  const torch::Tensor normed = adaln_norm->forward(tokens);
  torch::Tensor pose;  // raw (pre-activation) running estimate [1,S,9]
  std::vector<torch::Tensor> outputs;
  for (int it = 0; it < config_.iterations; ++it) {
    checkCancel(cancel_, "camera head iteration", it);
    const torch::Tensor input =
        linear(pose.defined() ? pose : empty_pose_tokens.expand({1, frames, kPoseDim}), embed_pose);
    // poseLN_modulation is SiLU then Linear; the product through linear() like every other.
    const auto mod = linear(torch::silu(input), modulation_).chunk(3, -1);  // shift, scale, gate
    torch::Tensor x = mod[2] * (normed * (1 + mod[1]) + mod[0]) + tokens;
    for (auto& block : trunk) x = block->forward(x);
    const torch::Tensor delta = pose_branch->forward(trunk_norm->forward(x));
    pose = pose.defined() ? pose + delta : delta;
    outputs.push_back(
        torch::cat({pose.narrow(-1, 0, 7), torch::relu(pose.narrow(-1, 7, 2))}, -1).squeeze(0));
  }
  return outputs;
}

}  // namespace carve::engine
