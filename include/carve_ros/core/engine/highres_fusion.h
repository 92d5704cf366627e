#pragma once

#include <torch/nn/module.h>
#include <torch/nn/modules/linear.h>
#include <torch/nn/modules/normalization.h>
#include <torch/nn/pimpl.h>

namespace carve::engine {

// CARVE's frame-wise cross-attention fusion block (DESIGN.md 2.4):
//   f = f_low + gate * proj(Attn(q(norm_q(f_low)), kv(norm_kv(f_high))))
// queries are the low-res patch tokens of a frame, keys/values the high-res patch tokens of the
// same frame (both carry the encoder's resized pos_embed, so no extra position code is needed).
// The scalar gate starts at carve.gate_init (0: the block is the identity). Parameter names are
// listed in checkpoint_keys.h.
class HighresFusionBlockImpl : public torch::nn::Module {
 public:
  HighresFusionBlockImpl(int64_t dim, int64_t num_heads, double gate_init);

  // low [S,Pl,C], high [S,Ph,C] -> [S,Pl,C]
  torch::Tensor forward(const torch::Tensor& low, const torch::Tensor& high);

  torch::nn::LayerNorm norm_q{nullptr}, norm_kv{nullptr};
  torch::nn::Linear q{nullptr}, kv{nullptr}, proj{nullptr};
  torch::Tensor gate;  // [1]

 private:
  int64_t num_heads_;
};
TORCH_MODULE(HighresFusionBlock);

}  // namespace carve::engine
