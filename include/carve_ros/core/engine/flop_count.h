#pragma once

#include "carve_ros/core/engine/model_config.h"

namespace carve::engine {

// Analytic cost of one window, in GFLOP (1 multiply-add = 2 FLOP), counting the matrix products
// and convolutions only (norms, softmax, activations and resampling are < 1% and left out).
// With S frames of HxW, p = patch_size, P = (H/p)(W/p) patches, R registers, and for a ViT block
// over N tokens of width C with MLP width M = mlp_ratio*C:
//   block(N, C, M) = 2N(3C^2 + C^2 + 2CM) + 4N^2 C        (qkv, proj, mlp; q k^T and a v)
//   encoder    = S [2 P C 3p^2 + depth_e * block(1+R+P, C, M)]      (twice for CARVE: P and s^2 P)
//   aggregator = depth * [S block(1+R+P, C, M) + block(S(1+R+P), C, M)]
//   CARVE fusion, per block and frame = 2 Pl C^2 + 4 Ph C^2 + 4 Pl Ph C + 2 Pl C^2
//   camera head = iterations * [trunk_depth * block(S, 2C, M') + 2S(9*2C + 2C*6C) + 2S(2C*C + C*9)]
//   DPT head, per frame: 1x1 projections, the transposed convs (2 * in_px * Cin * Cout * k^2),
//     the 3x3 "rn" convs, 7 residual units (2 3x3 convs each) and 4 1x1 out_convs at their
//     resolutions, output_conv1 (3x3, F -> F/2) at 8x the patch grid, and output_conv2
//     (3x3 F/2 -> 32, 1x1 32 -> output_dim) at the output size; twice (depth and point heads).
// For CARVE the heads' outputs are highres_scale x the input size.
struct FlopBreakdown {
  double encoder = 0, fusion = 0, aggregator = 0, camera_head = 0, depth_head = 0, point_head = 0;
  double total() const {
    return encoder + fusion + aggregator + camera_head + depth_head + point_head;
  }
};

FlopBreakdown countGflop(const ModelConfig& config, int frames, int height, int width);

}  // namespace carve::engine
