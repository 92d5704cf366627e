#pragma once

#include <ATen/core/Tensor.h>

namespace carve::engine {

// 2D rotary position embedding (VGGT's RoPE2D): the first half of each head's channels rotates
// with the token's y position, the second half with its x position; within a half, channel i
// pairs with channel i + D/4 at frequency base^(-4i/D).
struct Rope2d {
  at::Tensor cos;  // [1,1,N,D] tables for a fixed token layout, in the tokens' dtype
  at::Tensor sin;

  bool defined() const { return cos.defined(); }

  // Tables for positions [N,2] (y, x; integer-valued), head dim D, frequency base.
  static Rope2d make(const at::Tensor& positions, int64_t head_dim, double base,
                     at::ScalarType dtype);

  // The same tables repeated `times` along the token axis (global attention over frames).
  Rope2d repeat(int64_t times) const;

  // x [B,H,N,D] -> rotated x.
  at::Tensor apply(const at::Tensor& x) const;
};

// VGGT token positions for one frame: special tokens at (0,0), patch (r,c) at (r+1, c+1);
// [num_special + grid_h*grid_w, 2] float.
at::Tensor framePositions(int64_t num_special, int64_t grid_h, int64_t grid_w);

}  // namespace carve::engine
