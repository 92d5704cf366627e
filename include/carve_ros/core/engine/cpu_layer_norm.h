#pragma once

#include <torch/nn/modules/normalization.h>

namespace carve::engine {

// `norm` applied to x over its last dimension. On the CPU in bf16 this is the engine's own
// kernel, which reads x through its strides (e.g. the q or k heads straight out of the qkv
// projection), accumulates in float32 and rounds once: LibTorch 1.13's bf16 layer_norm is
// unvectorised (VGGT-1B in bf16, 2 frames 252x182: 24 % of the aggregator's CPU time, more than
// its attention). Everything else goes to norm->forward(x). x [..., C] with a contiguous last
// dimension in the bf16 case; returns a contiguous tensor of x's shape.
at::Tensor layerNorm(const at::Tensor& x, torch::nn::LayerNorm& norm);

}  // namespace carve::engine
