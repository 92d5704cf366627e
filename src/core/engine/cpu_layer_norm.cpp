#include "carve_ros/core/engine/cpu_layer_norm.h"

#include <algorithm>
#include <cmath>
#include <vector>

#include <ATen/ATen.h>

#include "carve_ros/core/engine/bf16_bits.h"
#include "carve_ros/core/engine/cpu_parallel.h"
#include "carve_ros/core/engine/lane_sum.h"

namespace carve::engine {
namespace {

// One row: two passes in float32 (mean, then the variance around it, as exact as LibTorch's
// float kernel), then the affine map. Cloned per ISA so the loops vectorise where the CPU can
// (the sums in lanes: with one running sum this kernel was 1.5-2.7x slower).
__attribute__((target_clones("avx512f", "avx2", "default"))) void normRow(
    const uint16_t* x, uint16_t* y, const float* weight, const float* bias, int64_t c, float eps,
    float* row) {
  for (int64_t i = 0; i < c; ++i) row[i] = bf16BitsToFloat(x[i]);
  const float mean = laneSum(row, c) / static_cast<float>(c);
  const float sq = laneSum(row, c, [mean](float v) { return (v - mean) * (v - mean); });
  const float rstd = 1.0F / std::sqrt(sq / static_cast<float>(c) + eps);
  for (int64_t i = 0; i < c; ++i) {
    y[i] = floatToBf16Bits((row[i] - mean) * rstd * weight[i] + bias[i]);
  }
}

at::Tensor bf16LayerNorm(const at::Tensor& x, const at::Tensor& weight, const at::Tensor& bias,
                         double eps) {
  const int64_t c = x.size(-1), rows = x.numel() / c, dims = x.dim() - 1;
  at::Tensor y = at::empty(x.sizes(), x.options().memory_format(at::MemoryFormat::Contiguous));
  const auto f32 = at::TensorOptions().dtype(at::kFloat);
  const at::Tensor w = weight.defined() ? weight.to(at::kFloat).contiguous() : at::ones({c}, f32);
  const at::Tensor b = bias.defined() ? bias.to(at::kFloat).contiguous() : at::zeros({c}, f32);
  const auto* in = reinterpret_cast<const uint16_t*>(x.data_ptr<c10::BFloat16>());
  auto* out = reinterpret_cast<uint16_t*>(y.data_ptr<c10::BFloat16>());
  const float* w_data = w.data_ptr<float>();
  const float* b_data = b.data_ptr<float>();
  const std::vector<int64_t> sizes(x.sizes().begin(), x.sizes().end() - 1);
  const std::vector<int64_t> strides(x.strides().begin(), x.strides().end() - 1);
  const auto feps = static_cast<float>(eps);
  // At least about 16k elements per worker: rows of 64 (q/k norms) and of 1024 alike.
  const int64_t grain = std::max<int64_t>(1, 16384 / c);
  parallelWorkers((rows + grain - 1) / grain, [&](int64_t worker, int64_t workers) {
    const int64_t per_worker = (rows + workers - 1) / workers;
    const int64_t begin = worker * per_worker, end = std::min(rows, begin + per_worker);
    std::vector<float> row(static_cast<std::size_t>(c));
    for (int64_t r = begin; r < end; ++r) {
      int64_t offset = 0;
      for (int64_t d = dims - 1, rest = r; d >= 0; --d) {
        offset += (rest % sizes[d]) * strides[d];
        rest /= sizes[d];
      }
      normRow(in + offset, out + r * c, w_data, b_data, c, feps, row.data());
    }
  });
  return y;
}

}  // namespace

at::Tensor layerNorm(const at::Tensor& x, torch::nn::LayerNorm& norm) {
  const auto& shape = norm->options.normalized_shape();
  if (x.is_cuda() || x.scalar_type() != at::kBFloat16 || x.stride(-1) != 1 || shape.size() != 1 ||
      shape[0] != x.size(-1) || x.numel() == 0) {
    return norm->forward(x);
  }
  return bf16LayerNorm(x, norm->weight, norm->bias, norm->options.eps());
}

}  // namespace carve::engine
