#pragma once

#include <cstdint>

#include <c10/util/BFloat16.h>
#include <torch/nn/modules/linear.h>

namespace carve::engine {

// Row-major matrix products on the CPU through oneDNN's C GEMM (dnnl_sgemm,
// dnnl_gemm_bf16bf16f32), which Debian's LibTorch already loads for its bf16 matmul. Why not
// at::mm: (1) called inside at::parallel_for, oneDNN runs sequentially on the calling thread, so
// a kernel can split its work over LibTorch's threads once instead of paying a thread
// hand-over per small product; (2) oneDNN threads through the same OpenMP pool as the rest of
// LibTorch and reads the calling thread's thread count, where fp32 at::mm goes to OpenBLAS's own
// pthread pool (sized process-wide, competing with OpenMP's on a small machine).
// The symbols are looked up weakly: a LibTorch that does not export them (pip builds link
// oneDNN privately) leaves cpuGemmAvailable() false and the callers use ATen.
bool cpuGemmAvailable();

// C[m,n] = alpha * A[m,k] * op(B) + beta * C, op(B) = B[k,n] or, with trans_b, B[n,k]^T.
// Leading dimensions in elements. Throws carve::Error if oneDNN reports a failure.
void cpuGemm(bool trans_b, int64_t m, int64_t n, int64_t k, float alpha, const float* a,
             int64_t lda, const float* b, int64_t ldb, float beta, float* c, int64_t ldc);
// The same with bf16 inputs and float32 accumulation and output.
void cpuGemm(bool trans_b, int64_t m, int64_t n, int64_t k, float alpha, const c10::BFloat16* a,
             int64_t lda, const c10::BFloat16* b, int64_t ldb, float beta, float* c, int64_t ldc);

// layer(x) = x W^T + b over x's last dimension. On the CPU with oneDNN present, in float32 or
// bf16 (x and the layer in the same dtype), this is cpuGemm (threaded by the calling thread's
// OpenMP count, see above; in float32 its single-core speed here equals OpenBLAS's AVX-512
// kernels), with the bias written first and accumulated into; bf16 accumulates in float32 and
// rounds once. Otherwise at::linear (bias fused into the product, unlike layer->forward).
// Returns a contiguous tensor.
at::Tensor linear(const at::Tensor& x, torch::nn::Linear& layer);

}  // namespace carve::engine
