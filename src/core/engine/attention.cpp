#include "carve_ros/core/engine/attention.h"

#include <algorithm>
#include <atomic>
#include <cmath>
#include <string>
#include <vector>

#include <ATen/ATen.h>
#include <ATen/record_function.h>
#include <torch/version.h>

#include "carve_ros/core/common/error.h"
#include "carve_ros/core/engine/cpu_gemm.h"
#include "carve_ros/core/engine/cpu_parallel.h"
#include "carve_ros/core/engine/cpu_softmax.h"

namespace carve::engine {

int attentionTileRows(int64_t num_queries, int64_t num_keys) {
  // 2 MiB of float scores: a score product of K = head_dim (64) repacks its whole key matrix
  // per call, so taller tiles pay that less often (one core, 2082 keys: 137 GF/s at 62 rows,
  // 195 at 256); more than this spills the tile out of a 1 MiB L2 between the two products.
  constexpr int64_t kScoreBytes = 2 * 1024 * 1024;
  const int64_t most =
      std::clamp<int64_t>(kScoreBytes / (4 * std::max<int64_t>(num_keys, 1)), 32, 512);
  // Equal tiles: 1041 queries as 3 x 347 rows, not 2 x 503 and a sliver of 35.
  const int64_t queries = std::max<int64_t>(num_queries, 1);
  const int64_t tiles = (queries + most - 1) / most;
  return static_cast<int>((queries + tiles - 1) / tiles);
}

at::Tensor naiveAttention(const at::Tensor& q, const at::Tensor& k, const at::Tensor& v) {
  const double scale = 1.0 / std::sqrt(static_cast<double>(q.size(-1)));
  at::Tensor scores = at::matmul(q * scale, k.transpose(-2, -1));
  return at::matmul(at::softmax(scores, -1), v);
}

namespace {

// ATen per tile: each product and each softmax is its own parallel region. Any dtype; the path
// for a LibTorch without oneDNN's GEMM (cpu_gemm.h).
at::Tensor atenTiledAttention(const at::Tensor& q, const at::Tensor& k, const at::Tensor& v,
                              int64_t tile) {
  const int64_t batch = q.size(0), heads = q.size(1), nq = q.size(2), dim = q.size(3);
  const int64_t nk = k.size(2);
  const double scale = 1.0 / std::sqrt(static_cast<double>(dim));
  const at::Tensor q3 = q.reshape({batch * heads, nq, dim}).contiguous();
  const at::Tensor k3 = k.reshape({batch * heads, nk, dim}).contiguous();
  const at::Tensor v3 = v.reshape({batch * heads, nk, dim}).contiguous();
  at::Tensor out = at::empty({batch * heads, nq, dim}, q.options());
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

// The last dimension contiguous (rows of a head are then a plain leading-dimension matrix).
at::Tensor rowMajor(const at::Tensor& t) { return t.stride(-1) == 1 ? t : t.contiguous(); }

// One parallel region for the whole attention: the (head, query tile) items are shared out
// to LibTorch's threads through a counter (a thread slowed by the rest of a shared machine takes
// fewer), and each runs its tile's two products (oneDNN, sequential on that thread) and softmax
// with its own buffers, in float32 whatever T is. q, k, v are read in place through their
// strides (e.g. straight out of the qkv projection) and the result is written token-major.
template <typename T>
at::Tensor fusedCpuAttention(const at::Tensor& q_in, const at::Tensor& k_in, const at::Tensor& v_in,
                             int64_t tile) {
  const at::Tensor q = rowMajor(q_in), k = rowMajor(k_in), v = rowMajor(v_in);
  const int64_t batch = q.size(0), heads = q.size(1), nq = q.size(2), dim = q.size(3);
  const int64_t nk = k.size(2);
  at::Tensor out = at::empty({batch, nq, heads, dim}, q.options());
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
      if constexpr (std::is_same_v<T, float>) {
        expRowsInPlace(s, rows, nk, inv_sum.data());
        cpuGemm(false, rows, dim, nk, 1.0F, s, nk, vh, v.stride(2), 0.0F, oh, ld_out);
        for (int64_t r = 0; r < rows; ++r) {
          float* o = oh + r * ld_out;
          for (int64_t d = 0; d < dim; ++d) o[d] *= inv_sum[r];
        }
      } else {
        expRowsToBf16(s, rows, nk, probs_t.data(), inv_sum.data());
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

at::Tensor attentionWithTileRows(const at::Tensor& q, const at::Tensor& k, const at::Tensor& v,
                                 int64_t tile_rows) {
  if (tile_rows < 1) {
    throw Error("attentionWithTileRows: tile_rows must be >= 1, got " + std::to_string(tile_rows));
  }
  if (cpuGemmAvailable() && q.numel() > 0 && k.size(2) > 0) {
    if (q.scalar_type() == at::kFloat) return fusedCpuAttention<float>(q, k, v, tile_rows);
    if (q.scalar_type() == at::kBFloat16) {
      return fusedCpuAttention<c10::BFloat16>(q, k, v, tile_rows);
    }
  }
  return atenTiledAttention(q, k, v, tile_rows);
}

at::Tensor attention(const at::Tensor& q, const at::Tensor& k, const at::Tensor& v) {
  if (q.is_cuda()) {
#if TORCH_VERSION_MAJOR >= 2
    return at::scaled_dot_product_attention(q, k, v).contiguous();
#else
    return naiveAttention(q, k, v).contiguous();
#endif
  }
  RECORD_FUNCTION("carve::attention", std::vector<c10::IValue>({}));
  return attentionWithTileRows(q, k, v, attentionTileRows(q.size(2), k.size(2)));
}

}  // namespace carve::engine
