#include "carve_ros/core/engine/transformer_block.h"

#include <torch/nn/functional/activation.h>

#include "carve_ros/core/engine/attention.h"
#include "carve_ros/core/engine/cpu_gemm.h"
#include "carve_ros/core/engine/cpu_layer_norm.h"

namespace carve::engine {
namespace {

// A LayerScale holder with the reference's submodule name, so the key is "ls1.gamma".
class LayerScaleImpl : public torch::nn::Module {
 public:
  explicit LayerScaleImpl(int64_t dim) { gamma = register_parameter("gamma", torch::ones({dim})); }
  torch::Tensor gamma;
};
TORCH_MODULE(LayerScale);

}  // namespace

MlpImpl::MlpImpl(int64_t in_features, int64_t hidden_features, int64_t out_features) {
  fc1 = register_module("fc1", torch::nn::Linear(in_features, hidden_features));
  fc2 = register_module("fc2", torch::nn::Linear(hidden_features, out_features));
}

torch::Tensor MlpImpl::forward(const torch::Tensor& x) {
  return linear(torch::gelu(linear(x, fc1)), fc2);
}

SelfAttentionImpl::SelfAttentionImpl(int64_t dim, int64_t num_heads, bool qk_norm)
    : num_heads_(num_heads) {
  qkv = register_module("qkv", torch::nn::Linear(dim, 3 * dim));
  if (qk_norm) {
    const int64_t head_dim = dim / num_heads;
    q_norm =
        register_module("q_norm", torch::nn::LayerNorm(torch::nn::LayerNormOptions({head_dim})));
    k_norm =
        register_module("k_norm", torch::nn::LayerNorm(torch::nn::LayerNormOptions({head_dim})));
  }
  proj = register_module("proj", torch::nn::Linear(dim, dim));
}

torch::Tensor SelfAttentionImpl::forward(const torch::Tensor& x, const Rope2d& rope) {
  const int64_t batch = x.size(0), tokens = x.size(1), dim = x.size(2);
  // [B,N,3C] -> 3 x [B,H,N,D]
  auto qkv_heads = linear(x, qkv)
                       .view({batch, tokens, 3, num_heads_, dim / num_heads_})
                       .permute({2, 0, 3, 1, 4});
  torch::Tensor q = qkv_heads[0], k = qkv_heads[1], v = qkv_heads[2];
  if (!q_norm.is_empty()) {
    q = layerNorm(q, q_norm);
    k = layerNorm(k, k_norm);
  }
  if (rope.defined()) {
    q = rope.apply(q);
    k = rope.apply(k);
  }
  torch::Tensor out = attention(q, k, v);  // [B,H,N,D]
  return linear(out.transpose(1, 2).reshape({batch, tokens, dim}), proj);
}

BlockImpl::BlockImpl(const BlockOptions& o) {
  norm1 = register_module(
      "norm1", torch::nn::LayerNorm(torch::nn::LayerNormOptions({o.dim}).eps(o.norm_eps)));
  attn = register_module("attn", SelfAttention(o.dim, o.num_heads, o.qk_norm));
  if (o.layerscale) ls1_gamma = register_module("ls1", LayerScale(o.dim))->gamma;
  norm2 = register_module(
      "norm2", torch::nn::LayerNorm(torch::nn::LayerNormOptions({o.dim}).eps(o.norm_eps)));
  const auto hidden = static_cast<int64_t>(static_cast<double>(o.dim) * o.mlp_ratio);
  mlp = register_module("mlp", Mlp(o.dim, hidden, o.dim));
  if (o.layerscale) ls2_gamma = register_module("ls2", LayerScale(o.dim))->gamma;
}

torch::Tensor BlockImpl::forward(const torch::Tensor& x, const Rope2d& rope) {
  torch::Tensor a = attn->forward(layerNorm(x, norm1), rope);
  torch::Tensor h = ls1_gamma.defined() ? torch::addcmul(x, a, ls1_gamma) : x + a;
  checkCancel(cancel_, "block MLP");
  torch::Tensor m = mlp->forward(layerNorm(h, norm2));
  return ls2_gamma.defined() ? h.addcmul_(m, ls2_gamma) : h.add_(m);
}

}  // namespace carve::engine
