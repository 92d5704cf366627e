#include "carve_ros/core/engine/attention.h"

#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstring>
#include <vector>

#include <ATen/ATen.h>
#include <ATen/record_function.h>
#include <torch/version.h>

#include "carve_ros/core/engine/cpu_gemm.h"
#include "carve_ros/core/engine/cpu_parallel.h"

namespace carve::engine {

int attentionTileRows(int64_t num_keys) {
  constexpr int64_t kScoreBytes = 512 * 1024;
  const int64_t rows = kScoreBytes / (4 * std::max<int64_t>(num_keys, 1));
  return static_cast<int>(std::clamp<int64_t>(rows, 32, 512));
}

at::Tensor naiveAttention(const at::Tensor& q, const at::Tensor& k, const at::Tensor& v) {
  const double scale = 1.0 / std::sqrt(static_cast<double>(q.size(-1)));
  at::Tensor scores = at::matmul(q * scale, k.transpose(-2, -1));
  return at::matmul(at::softmax(scores, -1), v);
}

namespace {

// ATen per tile: each product and each softmax is its own parallel region. Any dtype; the path
// for a LibTorch without oneDNN's GEMM (cpu_gemm.h).
at::Tensor atenTiledAttention(const at::Tensor& q, const at::Tensor& k, const at::Tensor& v) {
  const int64_t batch = q.size(0), heads = q.size(1), nq = q.size(2), dim = q.size(3);
  const int64_t nk = k.size(2);
  const double scale = 1.0 / std::sqrt(static_cast<double>(dim));
  const at::Tensor q3 = q.reshape({batch * heads, nq, dim}).contiguous();
  const at::Tensor k3 = k.reshape({batch * heads, nk, dim}).contiguous();
  const at::Tensor v3 = v.reshape({batch * heads, nk, dim}).contiguous();
  at::Tensor out = at::empty({batch * heads, nq, dim}, q.options());
  const int64_t tile = attentionTileRows(nk);
  // One score and one probability buffer, reused by every tile: no allocation in the loop.
  at::Tensor scores = at::empty({tile, nk}, q.options());
  at::Tensor probs = at::empty({tile, nk}, q.options());
  for (int64_t bh = 0; bh < batch * heads; ++bh) {
    const at::Tensor kt = k3[bh].t();
    const at::Tensor vh = v3[bh];
    const at::Tensor qh = q3[bh];
    const at::Tensor oh = out[bh];
    for (int64_t start = 0; start < nq; start += tile) {
      const int64_t rows = std::min(tile, nq - start);
      at::Tensor s = scores.narrow(0, 0, rows);
      at::Tensor p = probs.narrow(0, 0, rows);
      at::Tensor o = oh.narrow(0, start, rows);
      // beta = 0: the previous content of `s` is ignored, the scale is folded into the GEMM.
      at::addmm_out(s, s, qh.narrow(0, start, rows), kt, /*beta=*/0, /*alpha=*/scale);
      at::_softmax_out(p, s, -1, false);
      at::mm_out(o, p, vh);
    }
  }
  return out.view({batch, heads, nq, dim});
}

// The softmax of the fused path, in float32, as three per-row loops that the compiler
// vectorises per ISA (LibTorch 1.13's own CPU softmax is built for AVX2 here and takes three
// passes over the scores, plus one more to scale them): the exponentials are left unnormalised
// and the product's output rows are divided by their sums instead.
__attribute__((target_clones("avx512f", "avx2", "default"))) float rowMax(const float* x,
                                                                          int64_t n) {
  float lanes[16];
  std::fill(lanes, lanes + 16, x[0]);
  int64_t i = 0;
  for (; i + 16 <= n; i += 16) {
    for (int l = 0; l < 16; ++l) lanes[l] = std::max(lanes[l], x[i + l]);
  }
  float max = x[0];
  for (; i < n; ++i) max = std::max(max, x[i]);
  for (const float lane : lanes) max = std::max(max, lane);
  return max;
}

// x[i] = exp(x[i] - max) in place; returns their sum. Cephes' expf polynomial (relative error
// about 1e-7 on [-87, 0]; below -87 the value is 2^-126, nothing next to the row's 1).
__attribute__((target_clones("avx512f", "avx2", "default"))) float expShiftedInPlace(float* x,
                                                                                     float max,
                                                                                     int64_t n) {
  for (int64_t i = 0; i < n; ++i) {
    const float t = std::max(x[i] - max, -87.0F);
    // Round to nearest by the 1.5 * 2^23 shift (branch-free, so it vectorises): |r| <= ln(2)/2.
    const float fn = (t * 1.44269504088896341F + 12582912.0F) - 12582912.0F;
    const float r = t - fn * 0.693359375F - fn * -2.12194440e-4F;
    float p = 1.9875691500E-4F;
    p = p * r + 1.3981999507E-3F;
    p = p * r + 8.3334519073E-3F;
    p = p * r + 4.1665795894E-2F;
    p = p * r + 1.6666665459E-1F;
    p = p * r + 5.0000001201E-1F;
    p = p * (r * r) + r + 1.0F;
    const int32_t bits = (static_cast<int32_t>(fn) + 127) * (1 << 23);  // 2^fn
    float power;
    std::memcpy(&power, &bits, sizeof(power));
    x[i] = p * power;
  }
  float lanes[16] = {};
  int64_t i = 0;
  for (; i + 16 <= n; i += 16) {
    for (int l = 0; l < 16; ++l) lanes[l] += x[i + l];
  }
  float sum = 0.0F;
  for (; i < n; ++i) sum += x[i];
  for (const float lane : lanes) sum += lane;
  return sum;
}

// y = x rounded to bf16 (to nearest even, NaN kept), branch-free so that it vectorises.
__attribute__((target_clones("avx512f", "avx2", "default"))) void toBf16(const float* x,
                                                                         c10::BFloat16* y,
                                                                         int64_t n) {
  auto* out = reinterpret_cast<uint16_t*>(y);
  for (int64_t i = 0; i < n; ++i) {
    uint32_t bits;
    std::memcpy(&bits, &x[i], sizeof(bits));
    const uint32_t rounded = (bits + 0x7FFFU + ((bits >> 16) & 1U)) >> 16;
    out[i] = static_cast<uint16_t>(x[i] != x[i] ? 0x7FC0U : rounded);
  }
}

// Per row r of x [rows, n] (leading dimension n): x = exp(x - max_r), inv_sum[r] = 1 / sum.
void unnormalisedSoftmax(float* x, int64_t rows, int64_t n, float* inv_sum) {
  for (int64_t r = 0; r < rows; ++r) {
    float* row = x + r * n;
    inv_sum[r] = 1.0F / expShiftedInPlace(row, rowMax(row, n), n);
  }
}

// The last dimension contiguous (rows of a head are then a plain leading-dimension matrix).
at::Tensor rowMajor(const at::Tensor& t) { return t.stride(-1) == 1 ? t : t.contiguous(); }

// One parallel region for the whole attention: the (head, query tile) items are shared out
// to LibTorch's threads through a counter (a thread slowed by the rest of a shared machine takes
// fewer), and each runs its tile's two products (oneDNN, sequential on that thread) and softmax
// with its own buffers, in float32 whatever T is. q, k, v are read in place through their
// strides (e.g. straight out of the qkv projection) and the result is written token-major.
template <typename T>
at::Tensor fusedCpuAttention(const at::Tensor& q_in, const at::Tensor& k_in,
                             const at::Tensor& v_in) {
  const at::Tensor q = rowMajor(q_in), k = rowMajor(k_in), v = rowMajor(v_in);
  const int64_t batch = q.size(0), heads = q.size(1), nq = q.size(2), dim = q.size(3);
  const int64_t nk = k.size(2);
  at::Tensor out = at::empty({batch, nq, heads, dim}, q.options());
  const int64_t tile = attentionTileRows(nk);
  const int64_t tiles = (nq + tile - 1) / tile;
  const int64_t items = batch * heads * tiles;
  const auto scale = static_cast<float>(1.0 / std::sqrt(static_cast<double>(dim)));
  const T* q_data = q.data_ptr<T>();
  const T* k_data = k.data_ptr<T>();
  const T* v_data = v.data_ptr<T>();
  T* out_data = out.data_ptr<T>();
  const int64_t ld_out = heads * dim;
  std::atomic<int64_t> next{0};
  parallelWorkers(items, [&](int64_t, int64_t) {
    std::vector<float> scores(static_cast<std::size_t>(tile * nk));
    std::vector<float> inv_sum(static_cast<std::size_t>(tile));
    std::vector<T> probs_t;  // bf16: the exponentials in T and the output tile in float32
    std::vector<float> acc;
    if constexpr (!std::is_same_v<T, float>) {
      probs_t.resize(scores.size());
      acc.resize(static_cast<std::size_t>(tile * dim));
    }
    for (int64_t item; (item = next.fetch_add(1, std::memory_order_relaxed)) < items;) {
      const int64_t bh = item / tiles, b = bh / heads, h = bh % heads;
      const int64_t start = (item % tiles) * tile, rows = std::min(tile, nq - start);
      const T* qh = q_data + b * q.stride(0) + h * q.stride(1) + start * q.stride(2);
      const T* kh = k_data + b * k.stride(0) + h * k.stride(1);
      const T* vh = v_data + b * v.stride(0) + h * v.stride(1);
      T* oh = out_data + (b * nq + start) * ld_out + h * dim;
      float* s = scores.data();
      cpuGemm(/*trans_b=*/true, rows, nk, dim, scale, qh, q.stride(2), kh, k.stride(2), 0.0F, s,
              nk);
      unnormalisedSoftmax(s, rows, nk, inv_sum.data());
      if constexpr (std::is_same_v<T, float>) {
        cpuGemm(false, rows, dim, nk, 1.0F, s, nk, vh, v.stride(2), 0.0F, oh, ld_out);
        for (int64_t r = 0; r < rows; ++r) {
          float* o = oh + r * ld_out;
          for (int64_t d = 0; d < dim; ++d) o[d] *= inv_sum[r];
        }
      } else {
        toBf16(s, probs_t.data(), rows * nk);
        cpuGemm(false, rows, dim, nk, 1.0F, probs_t.data(), nk, vh, v.stride(2), 0.0F, acc.data(),
                dim);
        for (int64_t r = 0; r < rows; ++r) {
          for (int64_t d = 0; d < dim; ++d) {
            oh[r * ld_out + d] = static_cast<T>(acc[r * dim + d] * inv_sum[r]);
          }
        }
      }
    }
  });
  return out.permute({0, 2, 1, 3});
}

}  // namespace

at::Tensor attention(const at::Tensor& q, const at::Tensor& k, const at::Tensor& v) {
  if (q.is_cuda()) {
#if TORCH_VERSION_MAJOR >= 2
    return at::scaled_dot_product_attention(q, k, v).contiguous();
#else
    return naiveAttention(q, k, v).contiguous();
#endif
  }
  RECORD_FUNCTION("carve::attention", std::vector<c10::IValue>({}));
  if (cpuGemmAvailable() && q.numel() > 0 && k.size(2) > 0) {
    if (q.scalar_type() == at::kFloat) return fusedCpuAttention<float>(q, k, v);
    if (q.scalar_type() == at::kBFloat16) return fusedCpuAttention<c10::BFloat16>(q, k, v);
  }
  return atenTiledAttention(q, k, v);
}

}  // namespace carve::engine
