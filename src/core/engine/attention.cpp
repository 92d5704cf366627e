#include "carve_ros/core/engine/attention.h"

#include <algorithm>
#include <cmath>

#include <ATen/ATen.h>
#include <torch/version.h>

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

at::Tensor tiledAttention(const at::Tensor& q, const at::Tensor& k, const at::Tensor& v) {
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

}  // namespace

at::Tensor attention(const at::Tensor& q, const at::Tensor& k, const at::Tensor& v) {
  if (q.is_cuda()) {
#if TORCH_VERSION_MAJOR >= 2
    return at::scaled_dot_product_attention(q, k, v).contiguous();
#else
    return naiveAttention(q, k, v).contiguous();
#endif
  }
  return tiledAttention(q, k, v);
}

}  // namespace carve::engine
