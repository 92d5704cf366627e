#pragma once

#include <vector>

#include <torch/nn/module.h>
#include <torch/nn/modules/container/modulelist.h>
#include <torch/nn/modules/conv.h>
#include <torch/nn/modules/normalization.h>
#include <torch/nn/pimpl.h>

#include "carve_ros/core/engine/cancel_token.h"
#include "carve_ros/core/engine/model_config.h"
#include "carve_ros/core/engine/transformer_block.h"

namespace carve::engine {

// Non-overlapping patches -> tokens: conv (patch x patch, stride patch), registered "proj".
class PatchEmbedImpl : public torch::nn::Module {
 public:
  PatchEmbedImpl(int64_t patch_size, int64_t in_chans, int64_t embed_dim);
  torch::Tensor forward(const torch::Tensor& images);  // [B,3,H,W] -> [B,(H/p)*(W/p),C]
  torch::nn::Conv2d proj{nullptr};
};
TORCH_MODULE(PatchEmbed);

// The DINOv2 ViT with register tokens (the reference's DinoVisionTransformer as VGGT uses it):
// cls_token, pos_embed (for img_size, resized to the input grid), register_tokens, mask_token
// (unused at inference, present so checkpoints load), patch_embed.proj, blocks.N, norm.
class VisionEncoderImpl : public torch::nn::Module {
 public:
  VisionEncoderImpl(const EncoderConfig& config, int64_t img_size, int64_t patch_size);

  // Normalised images [B,3,H,W] -> final-norm patch tokens [B,(H/p)*(W/p),C].
  torch::Tensor forward(const torch::Tensor& images);

  // pos_embed resized to a grid of grid_h x grid_w patches: [1, 1 + grid_h*grid_w, C] in float32.
  torch::Tensor interpolatePosEmbed(int64_t grid_h, int64_t grid_w);

  // Checked before every block and inside it (null: never cancelled); see cancel_token.h.
  void setCancelToken(const CancelToken* token);

  PatchEmbed patch_embed{nullptr};
  torch::Tensor cls_token, pos_embed, register_tokens, mask_token;
  torch::nn::ModuleList blocks_list{nullptr};
  std::vector<Block> blocks;
  torch::nn::LayerNorm norm{nullptr};

 private:
  EncoderConfig config_;
  int64_t patch_size_;
  const CancelToken* cancel_ = nullptr;
};
TORCH_MODULE(VisionEncoder);

}  // namespace carve::engine
