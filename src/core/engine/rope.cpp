#include "carve_ros/core/engine/rope.h"

#include <ATen/ATen.h>

namespace carve::engine {

at::Tensor framePositions(int64_t num_special, int64_t grid_h, int64_t grid_w) {
  const auto opts = at::TensorOptions().dtype(at::kFloat);
  at::Tensor ys = at::arange(grid_h, opts).add_(1).view({grid_h, 1}).expand({grid_h, grid_w});
  at::Tensor xs = at::arange(grid_w, opts).add_(1).view({1, grid_w}).expand({grid_h, grid_w});
  at::Tensor patches = at::stack({ys.reshape(-1), xs.reshape(-1)}, 1);
  return at::cat({at::zeros({num_special, 2}, opts), patches}, 0);
}

Rope2d Rope2d::make(const at::Tensor& positions, int64_t head_dim, double base,
                    at::ScalarType dtype) {
  const int64_t half = head_dim / 2;  // channels per axis
  const auto f32 = at::TensorOptions().dtype(at::kFloat).device(positions.device());
  // Frequencies as the reference computes them: float32 exponents 2i/half.
  at::Tensor exponents = at::arange(0, half, 2, f32).div_(static_cast<double>(half));
  at::Tensor inv_freq = at::pow(base, exponents).reciprocal_();
  auto axisTables = [&](const at::Tensor& pos) {
    at::Tensor angles = at::outer(pos.to(at::kFloat), inv_freq);  // [N, half/2]
    angles = at::cat({angles, angles}, -1).to(dtype);             // [N, half]
    return std::make_pair(angles.cos(), angles.sin());
  };
  auto [cos_y, sin_y] = axisTables(positions.select(1, 0));
  auto [cos_x, sin_x] = axisTables(positions.select(1, 1));
  Rope2d rope;
  rope.cos = at::cat({cos_y, cos_x}, -1).unsqueeze(0).unsqueeze(0).contiguous();
  rope.sin = at::cat({sin_y, sin_x}, -1).unsqueeze(0).unsqueeze(0).contiguous();
  return rope;
}

Rope2d Rope2d::repeat(int64_t times) const {
  Rope2d out;
  out.cos = cos.repeat({1, 1, times, 1});
  out.sin = sin.repeat({1, 1, times, 1});
  return out;
}

at::Tensor Rope2d::apply(const at::Tensor& x) const {
  const int64_t d = x.size(-1);
  // Per axis half [a, b] (each D/4 wide) the rotation partner is [-b, a].
  at::Tensor parts = x.unflatten(-1, {2, 2, d / 4});
  at::Tensor rotated = at::stack({parts.select(-2, 1).neg(), parts.select(-2, 0)}, -2).flatten(-3);
  return at::addcmul(x * cos, rotated, sin);
}

}  // namespace carve::engine
