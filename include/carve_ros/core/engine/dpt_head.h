#pragma once

#include <memory>
#include <utility>
#include <vector>

#include <torch/nn/module.h>
#include <torch/nn/modules/container/modulelist.h>
#include <torch/nn/modules/container/sequential.h>
#include <torch/nn/modules/conv.h>
#include <torch/nn/modules/normalization.h>
#include <torch/nn/pimpl.h>

#include "carve_ros/core/engine/aggregator.h"
#include "carve_ros/core/engine/cancel_token.h"
#include "carve_ros/core/engine/model_config.h"

namespace carve::engine {

// DPT residual conv unit: relu -> conv1 -> relu -> conv2, plus relu(x). The reference's in-place
// ReLU overwrites x, so the residual it adds back is relu(x), not x.
class ResidualConvUnitImpl : public torch::nn::Module {
 public:
  explicit ResidualConvUnitImpl(int64_t features);
  torch::Tensor forward(const torch::Tensor& x);
  torch::nn::Conv2d conv1{nullptr}, conv2{nullptr};
};
TORCH_MODULE(ResidualConvUnit);

// DPT fusion block: [x0 + rcu1(x1)] -> rcu2 -> bilinear (align_corners) resize -> out_conv.
class FeatureFusionBlockImpl : public torch::nn::Module {
 public:
  FeatureFusionBlockImpl(int64_t features, bool has_residual);
  // skip undefined for the block without residual; size {h,w}, or empty for 2x.
  torch::Tensor forward(const torch::Tensor& x, const torch::Tensor& skip,
                        std::vector<int64_t> size);
  // Checked between its stages, which run at the head's highest resolutions (null: never
  // cancelled); see cancel_token.h.
  void setCancelToken(const CancelToken* token) { cancel_ = token; }

  torch::nn::Conv2d out_conv{nullptr};
  ResidualConvUnit resConfUnit1{nullptr}, resConfUnit2{nullptr};

 private:
  const CancelToken* cancel_ = nullptr;
};
TORCH_MODULE(FeatureFusionBlock);

// VGGT's DPT head (depth: output_dim 2, exp; points: output_dim 4, inv_log). Runs in float32 on
// chunks of at most 8 frames. With an output size larger than the input (CARVE), the fused
// features are upsampled to that size before the last convolutions (DESIGN.md 2.4).
class DptHeadImpl : public torch::nn::Module {
 public:
  DptHeadImpl(const DptHeadConfig& config, int64_t dim_in, int64_t patch_size);

  // -> (values [S,oh,ow,output_dim-1], confidence [S,oh,ow]); image_h/w is the network input
  // size, out_h/out_w the output size (equal to the input for VGGT).
  std::pair<torch::Tensor, torch::Tensor> forward(const AggregatorOutput& tokens, int64_t image_h,
                                                  int64_t image_w, int64_t out_h, int64_t out_w);

  static constexpr int64_t kFramesPerChunk = 8;

  // Checked before every chunk and between its stages (null: never cancelled); see
  // cancel_token.h.
  void setCancelToken(const CancelToken* token);

  torch::nn::LayerNorm norm{nullptr};
  torch::nn::ModuleList projects{nullptr}, resize_layers{nullptr};
  std::shared_ptr<torch::nn::Module> scratch;
  std::vector<torch::nn::Conv2d> layer_rn;      // scratch.layer{1..4}_rn
  std::vector<FeatureFusionBlock> refinenet;    // scratch.refinenet{1..4}
  torch::nn::Conv2d output_conv1{nullptr};      // scratch.output_conv1
  torch::nn::Sequential output_conv2{nullptr};  // scratch.output_conv2: conv, ReLU, conv

 private:
  std::pair<torch::Tensor, torch::Tensor> forwardChunk(const AggregatorOutput& tokens,
                                                       int64_t begin, int64_t count,
                                                       int64_t image_h, int64_t image_w,
                                                       int64_t out_h, int64_t out_w);
  DptHeadConfig config_;
  int64_t patch_size_;
  const CancelToken* cancel_ = nullptr;
};
TORCH_MODULE(DptHead);

// Adds DPT's sinusoidal UV position embedding (x 0.1) to a feature map [B,C,h,w] in place;
// the UV grid spans the image aspect image_w/image_h normalised by its diagonal.
void addDptPositionEmbedding(torch::Tensor& x, int64_t image_w, int64_t image_h);

}  // namespace carve::engine
