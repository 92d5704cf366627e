#pragma once

#include <ATen/core/Tensor.h>

namespace carve::engine {

// Scaled dot-product attention, softmax(q k^T / sqrt(D)) v, the one place every attention layer
// of the network goes through. q [B,H,Nq,D], k and v [B,H,Nk,D] (any strides) -> [B,H,Nq,D].
// On CPU the queries of each head are processed in tiles so that the score tile stays in cache
// and memory is O(tile * Nk) instead of O(H * Nq * Nk); with oneDNN's GEMM (cpu_gemm.h) the
// tiles of all heads share one parallel region, q/k/v are read through their strides, softmax
// runs in float32 (bf16 too), and the result is a [B,H,Nq,D] view of a token-major [B,Nq,H,D]
// buffer, so the layers' out.transpose(1, 2).reshape({B, Nq, H * D}) is free. On CUDA it is
// at::scaled_dot_product_attention when built against LibTorch >= 2.0 (contiguous).
at::Tensor attention(const at::Tensor& q, const at::Tensor& k, const at::Tensor& v);

// The textbook version with the full score matrix (what the reference computes); for tests.
at::Tensor naiveAttention(const at::Tensor& q, const at::Tensor& k, const at::Tensor& v);

// Query rows per CPU tile: about 2 MiB of float scores, at most 512 rows and at least 32 (or
// all the queries), the queries split into tiles of equal height.
int attentionTileRows(int64_t num_queries, int64_t num_keys);

// attention() on the CPU with tiles of tile_rows queries instead of attentionTileRows' choice:
// for benchmarks that compare tile heights.
at::Tensor attentionWithTileRows(const at::Tensor& q, const at::Tensor& k, const at::Tensor& v,
                                 int64_t tile_rows);

}  // namespace carve::engine
