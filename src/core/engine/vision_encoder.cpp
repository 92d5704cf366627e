#include "carve_ros/core/engine/vision_encoder.h"

#include <cmath>

#include <ATen/ATen.h>

#include "carve_ros/core/common/error.h"
#include "carve_ros/core/engine/cpu_layer_norm.h"

namespace carve::engine {

PatchEmbedImpl::PatchEmbedImpl(int64_t patch_size, int64_t in_chans, int64_t embed_dim) {
  proj = register_module(
      "proj", torch::nn::Conv2d(
                  torch::nn::Conv2dOptions(in_chans, embed_dim, patch_size).stride(patch_size)));
}

torch::Tensor PatchEmbedImpl::forward(const torch::Tensor& images) {
  return proj->forward(images).flatten(2).transpose(1, 2);
}

VisionEncoderImpl::VisionEncoderImpl(const EncoderConfig& config, int64_t img_size,
                                     int64_t patch_size)
    : config_(config), patch_size_(patch_size) {
  const int64_t dim = config.embed_dim;
  const int64_t grid = img_size / patch_size;
  // Registration order follows the reference module so named_parameters() reads alike.
  cls_token = register_parameter("cls_token", torch::zeros({1, 1, dim}));
  pos_embed = register_parameter("pos_embed", torch::zeros({1, grid * grid + 1, dim}));
  if (config.num_register_tokens > 0) {
    register_tokens =
        register_parameter("register_tokens", torch::zeros({1, config.num_register_tokens, dim}));
  }
  mask_token = register_parameter("mask_token", torch::zeros({1, dim}), /*requires_grad=*/false);
  patch_embed = register_module("patch_embed", PatchEmbed(patch_size, 3, dim));
  BlockOptions options;
  options.dim = dim;
  options.num_heads = config.num_heads;
  options.mlp_ratio = config.mlp_ratio;
  options.layerscale = config.layerscale;
  options.norm_eps = 1e-6;
  blocks_list = register_module("blocks", torch::nn::ModuleList());
  for (int i = 0; i < config.depth; ++i) {
    blocks.push_back(Block(options));
    blocks_list->push_back(blocks.back());
  }
  norm =
      register_module("norm", torch::nn::LayerNorm(torch::nn::LayerNormOptions({dim}).eps(1e-6)));
}

torch::Tensor VisionEncoderImpl::interpolatePosEmbed(int64_t grid_h, int64_t grid_w) {
  const torch::Tensor table = pos_embed.to(torch::kFloat);
  const int64_t n = table.size(1) - 1;
  const auto m = static_cast<int64_t>(std::llround(std::sqrt(static_cast<double>(n))));
  if (m * m != n)
    throw Error("encoder pos_embed: " + std::to_string(n) + " patches are not a square grid");
  if (grid_h == m && grid_w == m) return table;
  const int64_t dim = table.size(2);
  torch::Tensor patch_table = table.narrow(1, 1, n).reshape({1, m, m, dim}).permute({0, 3, 1, 2});
  torch::Tensor resized;
  const bool aa = config_.interpolate_antialias;
  if (config_.interpolate_offset != 0.0) {
    // Scale factors as the reference passes them: the output grid is floor(m * s).
    const double sy =
        (static_cast<double>(grid_h) + config_.interpolate_offset) / static_cast<double>(m);
    const double sx =
        (static_cast<double>(grid_w) + config_.interpolate_offset) / static_cast<double>(m);
    const std::vector<double> scales = {sy, sx};
    const at::ArrayRef<double> factors(scales);
    resized = aa ? at::_upsample_bicubic2d_aa(patch_table, c10::nullopt, false, factors)
                 : at::upsample_bicubic2d(patch_table, c10::nullopt, false, factors);
  } else {
    const std::vector<int64_t> size = {grid_h, grid_w};
    const at::IntArrayRef out_size(size);
    resized =
        aa ? at::_upsample_bicubic2d_aa(patch_table, out_size, false, c10::nullopt, c10::nullopt)
           : at::upsample_bicubic2d(patch_table, out_size, false, c10::nullopt, c10::nullopt);
  }
  if (resized.size(2) != grid_h || resized.size(3) != grid_w) {
    throw Error("encoder pos_embed: interpolate_offset " +
                std::to_string(config_.interpolate_offset) + " gives a " +
                std::to_string(resized.size(2)) + "x" + std::to_string(resized.size(3)) +
                " grid, expected " + std::to_string(grid_h) + "x" + std::to_string(grid_w));
  }
  resized = resized.permute({0, 2, 3, 1}).reshape({1, grid_h * grid_w, dim});
  return torch::cat({table.narrow(1, 0, 1), resized}, 1);
}

void VisionEncoderImpl::setCancelToken(const CancelToken* token) {
  cancel_ = token;
  for (auto& block : blocks) block->setCancelToken(token);
}

torch::Tensor VisionEncoderImpl::forward(const torch::Tensor& images) {
  const int64_t batch = images.size(0);
  const int64_t grid_h = images.size(2) / patch_size_, grid_w = images.size(3) / patch_size_;
  torch::Tensor x = patch_embed->forward(images);  // [B,P,C]
  x = torch::cat({cls_token.expand({batch, -1, -1}), x}, 1);
  x = x + interpolatePosEmbed(grid_h, grid_w).to(x.scalar_type());
  if (register_tokens.defined()) {
    x = torch::cat(
        {x.narrow(1, 0, 1), register_tokens.expand({batch, -1, -1}), x.narrow(1, 1, x.size(1) - 1)},
        1);
  }
  for (std::size_t i = 0; i < blocks.size(); ++i) {
    checkCancel(cancel_, "encoder block", static_cast<int>(i));
    x = blocks[i]->forward(x);
  }
  x = layerNorm(x, norm);
  const int64_t skip = 1 + config_.num_register_tokens;
  return x.narrow(1, skip, x.size(1) - skip);  // [B,P,C]
}

}  // namespace carve::engine
