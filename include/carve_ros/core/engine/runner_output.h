#pragma once

#include <vector>

#include <ATen/core/Tensor.h>

#include "carve_ros/core/engine/safetensors_writer.h"
#include "carve_ros/core/engine/tensor_runner.h"

namespace carve::engine {

// Everything one window produces, float32 on the CPU, batch dimension squeezed. Names and
// shapes are those of the reference fixture's expected.safetensors (plus `images`). A tensor
// that was not asked for (RunnerConfig::point_head, DerivedOutputs) is undefined.
struct RunnerOutput {
  at::Tensor images;              // [S,3,H,W] the preprocessed input in [0,1]
  at::Tensor pose_enc;            // [S,9]
  at::Tensor depth;               // [S,h,w,1] (h,w = output resolution)
  at::Tensor depth_conf;          // [S,h,w]
  at::Tensor world_points;        // [S,h,w,3]
  at::Tensor world_points_conf;   // [S,h,w]
  at::Tensor extrinsic;           // [S,3,4] camera-from-world
  at::Tensor intrinsic;           // [S,3,3] in output pixels
  at::Tensor unprojected_points;  // [S,h,w,3] depth through the predicted cameras
  double inference_ms = 0.0;      // network + decoding

  std::vector<NamedTensor> named() const;  // the defined ones, in the order above
};

}  // namespace carve::engine
