#include "carve_ros/core/engine/vggt.h"

#include <c10/core/InferenceMode.h>

#include "carve_ros/core/common/error.h"
#include "carve_ros/core/engine/engine_settings.h"

namespace carve::engine {

VggtImpl::VggtImpl(const ModelConfig& config) : config_(config) {
  if (const std::string err = config.validate(); !err.empty()) throw Error("model config: " + err);
  const int64_t dim_in = 2 * config.aggregator.embed_dim;
  aggregator = register_module("aggregator", Aggregator(config));
  camera_head = register_module("camera_head", CameraHead(config.camera_head));
  point_head = register_module("point_head", DptHead(config.point_head, dim_in, config.patch_size));
  depth_head = register_module("depth_head", DptHead(config.depth_head, dim_in, config.patch_size));
}

void VggtImpl::setCancelToken(const CancelToken* token) {
  aggregator->setCancelToken(token);
  camera_head->setCancelToken(token);
  depth_head->setCancelToken(token);
  point_head->setCancelToken(token);
}

void VggtImpl::setBackboneDtype(torch::ScalarType dtype) {
  if (dtype != torch::kFloat && dtype != torch::kBFloat16 && dtype != torch::kHalf) {
    throw Error("backbone dtype must be float32, bfloat16 or float16, got " +
                std::string(c10::toString(dtype)));
  }
  if (dtype == torch::kHalf && !aggregator->camera_token.is_cuda()) {
    throw Error(
        "backbone dtype fp16 is not supported on CPU (LibTorch's CPU GEMM has no half); "
        "use fp32 or bf16, or run on CUDA");
  }
  aggregator->to(dtype);
  backbone_dtype_ = dtype;
}

VggtOutput VggtImpl::forward(const torch::Tensor& images, const torch::Tensor& images_highres) {
  c10::InferenceMode guard;
  if (images.dim() != 4 || images.size(1) != 3) {
    throw Error("VGGT input: expected images [S,3,H,W], got " +
                std::string(c10::str(images.sizes())));
  }
  const int64_t height = images.size(2), width = images.size(3);
  VggtOutput out;
  out.tokens = aggregator->forward(images, images_highres);
  // Heads in float32 whatever the backbone ran in.
  for (auto& layer : out.tokens.layers) layer = layer.to(torch::kFloat);
  out.pose_enc = camera_head->forward(out.tokens.layer(config_.aggregator.depth - 1)).back();
  const int64_t scale = config_.carve.enabled ? config_.carve.highres_scale : 1;
  const int64_t out_h = height * scale, out_w = width * scale;
  auto [depth, depth_conf] = depth_head->forward(out.tokens, height, width, out_h, out_w);
  out.depth = depth;
  out.depth_conf = depth_conf;
  if (point_head_enabled_) {
    auto [points, points_conf] = point_head->forward(out.tokens, height, width, out_h, out_w);
    out.world_points = points;
    out.world_points_conf = points_conf;
  }
  return out;
}

torch::ScalarType parseBackboneDtype(const std::string& name) {
  switch (enumFromName(dtypeNames(), name, "dtype")) {
    case Dtype::kBf16:
      return torch::kBFloat16;
    case Dtype::kFp16:
      return torch::kHalf;
    case Dtype::kFp32:
      break;
  }
  return torch::kFloat;
}

}  // namespace carve::engine
