#pragma once

#include <torch/nn/module.h>
#include <torch/nn/modules/linear.h>
#include <torch/nn/modules/normalization.h>
#include <torch/nn/pimpl.h>

#include "carve_ros/core/engine/cancel_token.h"
#include "carve_ros/core/engine/rope.h"

namespace carve::engine {

// The pre-norm ViT block shared by the encoder, the aggregator and the camera head. Registration
// names follow the reference state dict: norm1, attn.{qkv,q_norm,k_norm,proj}, ls1, norm2,
// mlp.{fc1,fc2}, ls2.

struct BlockOptions {
  int64_t dim = 1024;
  int64_t num_heads = 16;
  double mlp_ratio = 4.0;
  bool qk_norm = false;    // per-head LayerNorm (eps 1e-5) on q and k
  bool layerscale = true;  // ls1/ls2 gammas
  double norm_eps = 1e-5;  // norm1/norm2 (the DINOv2 encoder uses 1e-6)
};

// fc1 -> GELU (erf) -> fc2.
class MlpImpl : public torch::nn::Module {
 public:
  MlpImpl(int64_t in_features, int64_t hidden_features, int64_t out_features);
  torch::Tensor forward(const torch::Tensor& x);
  torch::nn::Linear fc1{nullptr}, fc2{nullptr};
};
TORCH_MODULE(Mlp);

// Multi-head self-attention with optional QK-norm and 2D RoPE.
class SelfAttentionImpl : public torch::nn::Module {
 public:
  SelfAttentionImpl(int64_t dim, int64_t num_heads, bool qk_norm);
  // x [B,N,C]; rope tables for the N tokens or undefined.
  torch::Tensor forward(const torch::Tensor& x, const Rope2d& rope = {});
  int64_t num_heads() const { return num_heads_; }

  torch::nn::Linear qkv{nullptr}, proj{nullptr};
  torch::nn::LayerNorm q_norm{nullptr}, k_norm{nullptr};

 private:
  int64_t num_heads_;
};
TORCH_MODULE(SelfAttention);

class BlockImpl : public torch::nn::Module {
 public:
  explicit BlockImpl(const BlockOptions& options);
  // x [B,N,C] -> [B,N,C]; never modifies x (callers keep it as an intermediate).
  torch::Tensor forward(const torch::Tensor& x, const Rope2d& rope = {});

  // Checked between the attention and the MLP, which halves the longest uncancellable stretch
  // of a CPU forward (null: never cancelled); see cancel_token.h.
  void setCancelToken(const CancelToken* token) { cancel_ = token; }

  torch::nn::LayerNorm norm1{nullptr}, norm2{nullptr};
  SelfAttention attn{nullptr};
  Mlp mlp{nullptr};
  torch::Tensor ls1_gamma, ls2_gamma;  // "ls1.gamma", "ls2.gamma" (undefined without layerscale)

 private:
  const CancelToken* cancel_ = nullptr;
};
TORCH_MODULE(Block);

}  // namespace carve::engine
