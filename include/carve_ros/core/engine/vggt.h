#pragma once

#include <vector>

#include <torch/nn/module.h>
#include <torch/nn/pimpl.h>

#include "carve_ros/core/engine/aggregator.h"
#include "carve_ros/core/engine/camera_head.h"
#include "carve_ros/core/engine/dpt_head.h"
#include "carve_ros/core/engine/model_config.h"

namespace carve::engine {

// What the network predicts for one window of S frames (batch squeezed), float32.
// Maps are at the network input size for VGGT and at highres_scale x that size for CARVE.
struct VggtOutput {
  torch::Tensor pose_enc;    // [S,9]: t (3), quaternion XYZW (4), fov_v, fov_h (rad)
  torch::Tensor depth;       // [S,H,W,1]
  torch::Tensor depth_conf;  // [S,H,W]
  // [S,H,W,3] in frame 0's camera coordinates and [S,H,W]; undefined when the point head is off
  // (setPointHeadEnabled).
  torch::Tensor world_points;
  torch::Tensor world_points_conf;
  AggregatorOutput tokens;  // the kept aggregator layers, cast to float32
};

// VGGT / CARVE. Registration names equal the reference state-dict keys ("aggregator.",
// "camera_head.", "depth_head.", "point_head."; no track head), so named_parameters() matches a
// released model.safetensors; CARVE's extra keys are in checkpoint_keys.h.
class VggtImpl : public torch::nn::Module {
 public:
  explicit VggtImpl(const ModelConfig& config);

  // images [S,3,H,W] in [0,1], H and W multiples of the patch size. For CARVE,
  // images_highres [S,3,sH,sW] is the same frames at highres_scale (undefined: bicubic
  // upsampling of `images`). Runs without autograd; the heads run in float32.
  VggtOutput forward(const torch::Tensor& images, const torch::Tensor& images_highres = {});

  // Backbone (aggregator) precision: kFloat, kBFloat16 or kHalf; heads stay float32, as the
  // reference's autocast does. Throws carve::Error for kHalf on CPU (no half GEMM there).
  void setBackboneDtype(torch::ScalarType dtype);
  torch::ScalarType backboneDtype() const { return backbone_dtype_; }

  // Whether forward() runs the point head (default true). Off, world_points and
  // world_points_conf stay undefined and everything else is unchanged, bit for bit (the heads
  // are independent of each other).
  void setPointHeadEnabled(bool enabled) { point_head_enabled_ = enabled; }
  bool pointHeadEnabled() const { return point_head_enabled_; }

  // Lets another thread abandon forward(): every module checks `token` between its blocks and
  // forward() then throws carve::Cancelled (cancel_token.h). Null (the default): never
  // cancelled. The token must outlive the model or be reset to null.
  void setCancelToken(const CancelToken* token);

  const ModelConfig& config() const { return config_; }

  Aggregator aggregator{nullptr};
  CameraHead camera_head{nullptr};
  DptHead point_head{nullptr}, depth_head{nullptr};

 private:
  ModelConfig config_;
  torch::ScalarType backbone_dtype_ = torch::kFloat;
  bool point_head_enabled_ = true;
};
TORCH_MODULE(Vggt);

// A name of dtypeNames() (engine_settings.h) -> scalar type; anything else is a carve::Error
// listing the names.
torch::ScalarType parseBackboneDtype(const std::string& name);

}  // namespace carve::engine
