#include "carve_ros/core/engine/aggregator.h"

#include <algorithm>

#include <ATen/ATen.h>

#include "carve_ros/core/common/error.h"
#include "carve_ros/core/engine/rope.h"

namespace carve::engine {

const torch::Tensor& AggregatorOutput::layer(int index) const {
  for (size_t i = 0; i < layer_indices.size(); ++i) {
    if (layer_indices[i] == index) return layers[i];
  }
  throw Error("aggregator layer " + std::to_string(index) + " was not kept");
}

AggregatorImpl::AggregatorImpl(const ModelConfig& config) : config_(config) {
  const auto& a = config.aggregator;
  patch_embed = register_module("patch_embed",
                                VisionEncoder(config.encoder, config.img_size, config.patch_size));
  BlockOptions options;
  options.dim = a.embed_dim;
  options.num_heads = a.num_heads;
  options.mlp_ratio = a.mlp_ratio;
  options.qk_norm = a.qk_norm;
  options.layerscale = true;
  options.norm_eps = 1e-5;
  frame_blocks_list = register_module("frame_blocks", torch::nn::ModuleList());
  global_blocks_list = register_module("global_blocks", torch::nn::ModuleList());
  for (int i = 0; i < a.depth; ++i) {
    frame_blocks.push_back(Block(options));
    frame_blocks_list->push_back(frame_blocks.back());
    global_blocks.push_back(Block(options));
    global_blocks_list->push_back(global_blocks.back());
  }
  camera_token = register_parameter("camera_token", torch::zeros({1, 2, 1, a.embed_dim}));
  register_token = register_parameter("register_token",
                                      torch::zeros({1, 2, a.num_register_tokens, a.embed_dim}));
  if (config.carve.enabled) {
    highres_fusion_list = register_module("highres_fusion", torch::nn::ModuleList());
    for (int i = 0; i < config.carve.fusion_blocks; ++i) {
      highres_fusion.push_back(
          HighresFusionBlock(a.embed_dim, config.carve.num_heads, config.carve.gate_init));
      highres_fusion_list->push_back(highres_fusion.back());
    }
  }
}

torch::Tensor AggregatorImpl::normalize(const torch::Tensor& images) const {
  // ImageNet statistics; kept out of the state dict as in the reference (non-persistent).
  const auto opts = images.options().dtype(torch::kFloat);
  const torch::Tensor mean = torch::tensor({0.485, 0.456, 0.406}, opts).view({1, 3, 1, 1});
  const torch::Tensor std = torch::tensor({0.229, 0.224, 0.225}, opts).view({1, 3, 1, 1});
  return ((images.to(torch::kFloat) - mean) / std).to(camera_token.scalar_type());
}

torch::Tensor AggregatorImpl::encode(const torch::Tensor& images,
                                     const torch::Tensor& images_highres) {
  const int64_t patch = config_.patch_size;
  if (images.dim() != 4 || images.size(1) != 3) {
    throw Error("aggregator input: expected images [S,3,H,W], got " +
                std::string(c10::str(images.sizes())));
  }
  if (images.size(2) % patch != 0 || images.size(3) % patch != 0) {
    throw Error("aggregator input: image size " + std::to_string(images.size(3)) + "x" +
                std::to_string(images.size(2)) + " is not a multiple of the patch size " +
                std::to_string(patch));
  }
  torch::Tensor tokens = patch_embed->forward(normalize(images));  // [S,P,C]
  if (!config_.carve.enabled) return tokens;
  const int64_t scale = config_.carve.highres_scale;
  torch::Tensor high = images_highres;
  if (!high.defined()) {
    const std::vector<int64_t> size = {images.size(2) * scale, images.size(3) * scale};
    high = at::upsample_bicubic2d(images.to(torch::kFloat), at::IntArrayRef(size), false,
                                  c10::nullopt, c10::nullopt)
               .clamp(0.0, 1.0);
  }
  if (high.dim() != 4 || high.size(0) != images.size(0) || high.size(1) != 3 ||
      high.size(2) != images.size(2) * scale || high.size(3) != images.size(3) * scale) {
    throw Error("aggregator high-res input: expected [" + std::to_string(images.size(0)) + ",3," +
                std::to_string(images.size(2) * scale) + "," +
                std::to_string(images.size(3) * scale) + "], got " +
                std::string(c10::str(high.sizes())));
  }
  torch::Tensor high_tokens = patch_embed->forward(normalize(high));  // [S,s^2 P,C]
  for (std::size_t i = 0; i < highres_fusion.size(); ++i) {
    checkCancel(cancel_, "highres fusion block", static_cast<int>(i));
    tokens = highres_fusion[i]->forward(tokens, high_tokens);
  }
  return tokens;
}

void AggregatorImpl::setCancelToken(const CancelToken* token) {
  cancel_ = token;
  patch_embed->setCancelToken(token);
  for (auto& block : frame_blocks) block->setCancelToken(token);
  for (auto& block : global_blocks) block->setCancelToken(token);
}

AggregatorOutput AggregatorImpl::forward(const torch::Tensor& images,
                                         const torch::Tensor& images_highres) {
  const auto& a = config_.aggregator;
  const int64_t frames = images.size(0);
  AggregatorOutput out;
  out.grid_h = images.size(2) / config_.patch_size;
  out.grid_w = images.size(3) / config_.patch_size;
  out.patch_start_idx = 1 + a.num_register_tokens;
  out.layer_indices = config_.keptLayers();

  torch::Tensor patches = encode(images, images_highres);
  // Slot 0 for the first frame, slot 1 for all others.
  auto special = [frames](const torch::Tensor& table) {
    torch::Tensor first = table.select(1, 0);  // [1,X,C]
    if (frames == 1) return first;
    return torch::cat({first, table.select(1, 1).expand({frames - 1, -1, -1})}, 0);
  };
  torch::Tensor tokens = torch::cat({special(camera_token), special(register_token), patches}, 1);
  const int64_t per_frame = tokens.size(1), dim = tokens.size(2);

  Rope2d frame_rope, global_rope;
  if (a.rope_freq > 0) {
    const torch::Tensor pos =
        framePositions(out.patch_start_idx, out.grid_h, out.grid_w).to(tokens.device());
    frame_rope = Rope2d::make(pos, dim / a.num_heads, a.rope_freq, tokens.scalar_type());
    global_rope = frame_rope.repeat(frames);
  }

  const std::vector<int>& kept = out.layer_indices;
  int frame_idx = 0, global_idx = 0;
  const int groups = a.depth / a.aa_block_size;
  std::vector<torch::Tensor> frame_outputs(a.aa_block_size), global_outputs(a.aa_block_size);
  for (int g = 0; g < groups; ++g) {
    for (const std::string& kind : a.aa_order) {
      const bool is_frame = kind == "frame";
      for (int i = 0; i < a.aa_block_size; ++i) {
        const int layer = g * a.aa_block_size + i;
        const bool keep = std::binary_search(kept.begin(), kept.end(), layer);
        checkCancel(cancel_, is_frame ? "aggregator frame block" : "aggregator global block",
                    layer);
        if (is_frame) {
          tokens =
              frame_blocks[frame_idx++]->forward(tokens.view({frames, per_frame, dim}), frame_rope);
          frame_outputs[i] = keep ? tokens.view({frames, per_frame, dim}) : torch::Tensor();
        } else {
          tokens = global_blocks[global_idx++]->forward(tokens.view({1, frames * per_frame, dim}),
                                                        global_rope);
          global_outputs[i] = keep ? tokens.view({frames, per_frame, dim}) : torch::Tensor();
        }
      }
    }
    for (int i = 0; i < a.aa_block_size; ++i) {
      const int layer = g * a.aa_block_size + i;
      if (!std::binary_search(kept.begin(), kept.end(), layer)) continue;
      out.layers.push_back(torch::cat({frame_outputs[i], global_outputs[i]}, -1));
      frame_outputs[i] = global_outputs[i] = torch::Tensor();
    }
  }
  return out;
}

}  // namespace carve::engine
