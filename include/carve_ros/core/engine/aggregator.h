#pragma once

#include <vector>

#include <torch/nn/module.h>
#include <torch/nn/modules/container/modulelist.h>
#include <torch/nn/pimpl.h>

#include "carve_ros/core/engine/cancel_token.h"
#include "carve_ros/core/engine/highres_fusion.h"
#include "carve_ros/core/engine/model_config.h"
#include "carve_ros/core/engine/transformer_block.h"
#include "carve_ros/core/engine/vision_encoder.h"

namespace carve::engine {

// The aggregator layers the heads read. layers[i] is the output of aggregator layer
// layer_indices[i]: concat(frame tokens, global tokens) [S,P,2C] in the backbone dtype.
struct AggregatorOutput {
  std::vector<int> layer_indices;  // ascending (ModelConfig::keptLayers())
  std::vector<torch::Tensor> layers;
  int64_t patch_start_idx = 0;     // 1 camera token + registers
  int64_t grid_h = 0, grid_w = 0;  // patches per column / row

  const torch::Tensor& layer(int index) const;  // by aggregator layer index; throws if not kept
};

// VGGT's alternating-attention aggregator: DINOv2 patch embedding ("patch_embed"), camera and
// register tokens (slot 0 for the first frame, slot 1 for the others), frame_blocks and
// global_blocks with QK-norm, 2D RoPE and LayerScale. With carve.enabled it also encodes the 2x
// image with the same encoder and fuses it into the low-res patch tokens ("highres_fusion").
class AggregatorImpl : public torch::nn::Module {
 public:
  explicit AggregatorImpl(const ModelConfig& config);

  // images [S,3,H,W] in [0,1] (float32); images_highres [S,3,sH,sW] for CARVE (undefined:
  // bicubic upsampling of `images`). Runs in the dtype of the parameters.
  AggregatorOutput forward(const torch::Tensor& images, const torch::Tensor& images_highres = {});

  // Low-res patch tokens after the CARVE fusion (before the special tokens are added), [S,P,C].
  torch::Tensor encode(const torch::Tensor& images, const torch::Tensor& images_highres = {});

  // Checked before every frame/global block and inside it, and passed to the encoder (null:
  // never cancelled); see cancel_token.h.
  void setCancelToken(const CancelToken* token);

  VisionEncoder patch_embed{nullptr};
  torch::Tensor camera_token, register_token;
  torch::nn::ModuleList frame_blocks_list{nullptr}, global_blocks_list{nullptr};
  std::vector<Block> frame_blocks, global_blocks;
  torch::nn::ModuleList highres_fusion_list{nullptr};
  std::vector<HighresFusionBlock> highres_fusion;

 private:
  torch::Tensor normalize(const torch::Tensor& images) const;
  ModelConfig config_;
  const CancelToken* cancel_ = nullptr;
};
TORCH_MODULE(Aggregator);

}  // namespace carve::engine
