#include "carve_ros/core/engine/highres_fusion.h"

#include "carve_ros/core/engine/attention.h"
#include "carve_ros/core/engine/cpu_gemm.h"
#include "carve_ros/core/engine/cpu_layer_norm.h"

namespace carve::engine {

HighresFusionBlockImpl::HighresFusionBlockImpl(int64_t dim, int64_t num_heads, double gate_init)
    : num_heads_(num_heads) {
  norm_q = register_module("norm_q", torch::nn::LayerNorm(torch::nn::LayerNormOptions({dim})));
  norm_kv = register_module("norm_kv", torch::nn::LayerNorm(torch::nn::LayerNormOptions({dim})));
  q = register_module("q", torch::nn::Linear(dim, dim));
  kv = register_module("kv", torch::nn::Linear(dim, 2 * dim));
  proj = register_module("proj", torch::nn::Linear(dim, dim));
  gate = register_parameter("gate", torch::full({1}, gate_init));
}

torch::Tensor HighresFusionBlockImpl::forward(const torch::Tensor& low, const torch::Tensor& high) {
  const int64_t frames = low.size(0), nl = low.size(1), nh = high.size(1), dim = low.size(2);
  const int64_t head_dim = dim / num_heads_;
  // The transformer blocks' linear() and layerNorm(): oneDNN's GEMM with the bias fused, the
  // bf16 norm without a float32 round trip.
  torch::Tensor queries =
      linear(layerNorm(low, norm_q), q).view({frames, nl, num_heads_, head_dim}).transpose(1, 2);
  torch::Tensor keys_values = linear(layerNorm(high, norm_kv), kv)
                                  .view({frames, nh, 2, num_heads_, head_dim})
                                  .permute({2, 0, 3, 1, 4});
  torch::Tensor fused = attention(queries, keys_values[0], keys_values[1]);  // [S,H,Pl,D]
  fused = linear(fused.transpose(1, 2).reshape({frames, nl, dim}), proj);
  return torch::addcmul(low, fused, gate);
}

}  // namespace carve::engine
