#include "carve_ros/core/engine/cpu_gemm.h"

#include <algorithm>
#include <string>
#include <vector>

#include <ATen/ATen.h>
#include <ATen/record_function.h>

#include "carve_ros/core/common/error.h"

// oneDNN's C API (dnnl.h is not installed with Debian's LibTorch): dnnl_dim_t is int64_t and
// dnnl_status_t an enum whose success value is 0. Weak: resolved at load time from the libdnnl
// LibTorch depends on, or null.
extern "C" {
int dnnl_sgemm(char transa, char transb, int64_t m, int64_t n, int64_t k, float alpha,
               const float* a, int64_t lda, const float* b, int64_t ldb, float beta, float* c,
               int64_t ldc) __attribute__((weak));
int dnnl_gemm_bf16bf16f32(char transa, char transb, int64_t m, int64_t n, int64_t k, float alpha,
                          const uint16_t* a, int64_t lda, const uint16_t* b, int64_t ldb,
                          float beta, float* c, int64_t ldc) __attribute__((weak));
}

namespace carve::engine {
namespace {

void check(int status, const char* which, int64_t m, int64_t n, int64_t k) {
  if (status == 0) return;
  throw Error(std::string(which) + " failed with status " + std::to_string(status) + " for " +
              std::to_string(m) + "x" + std::to_string(n) + "x" + std::to_string(k));
}

}  // namespace

bool cpuGemmAvailable() { return dnnl_sgemm != nullptr && dnnl_gemm_bf16bf16f32 != nullptr; }

void cpuGemm(bool trans_b, int64_t m, int64_t n, int64_t k, float alpha, const float* a,
             int64_t lda, const float* b, int64_t ldb, float beta, float* c, int64_t ldc) {
  if (!cpuGemmAvailable()) throw Error("cpuGemm: this LibTorch does not export oneDNN's GEMM");
  check(dnnl_sgemm('N', trans_b ? 'T' : 'N', m, n, k, alpha, a, lda, b, ldb, beta, c, ldc),
        "dnnl_sgemm", m, n, k);
}

void cpuGemm(bool trans_b, int64_t m, int64_t n, int64_t k, float alpha, const c10::BFloat16* a,
             int64_t lda, const c10::BFloat16* b, int64_t ldb, float beta, float* c, int64_t ldc) {
  if (!cpuGemmAvailable()) throw Error("cpuGemm: this LibTorch does not export oneDNN's GEMM");
  static_assert(sizeof(c10::BFloat16) == sizeof(uint16_t), "bf16 is 16 bits");
  check(dnnl_gemm_bf16bf16f32('N', trans_b ? 'T' : 'N', m, n, k, alpha,
                              reinterpret_cast<const uint16_t*>(a), lda,
                              reinterpret_cast<const uint16_t*>(b), ldb, beta, c, ldc),
        "dnnl_gemm_bf16bf16f32", m, n, k);
}

namespace {

// The rows of x as a [m, k] matrix with unit column stride, read in place where x allows.
at::Tensor rowMatrix(const at::Tensor& x, int64_t k) {
  at::Tensor rows = x.reshape({-1, k});
  if (rows.stride(1) != 1 || rows.stride(0) < k) rows = rows.contiguous();
  return rows;
}

at::Tensor withOutputWidth(const at::Tensor& y, const at::Tensor& x, int64_t n) {
  std::vector<int64_t> shape(x.sizes().begin(), x.sizes().end());
  shape.back() = n;
  return y.view(shape);
}

// bf16: oneDNN's bf16 GEMM accumulates in float32 into a float32 block that starts as the bias,
// rounded to bf16 once per block. LibTorch's bf16 at::linear is slower here (VGGT-1B's shapes,
// 2 threads: 640-740 GFLOP/s against 860-880). Blocks of rows keep the float32 copy at 16 MiB
// whatever the number of tokens.
at::Tensor bf16Linear(const at::Tensor& x, const at::Tensor& weight, const at::Tensor& bias) {
  const int64_t k = weight.size(1), n = weight.size(0);
  const at::Tensor rows = rowMatrix(x, k);
  const int64_t m = rows.size(0);
  at::Tensor y = at::empty({m, n}, x.options().memory_format(at::MemoryFormat::Contiguous));
  constexpr int64_t kBlockBytes = 16 * 1024 * 1024;
  const int64_t block = std::min(m, std::max<int64_t>(64, kBlockBytes / (4 * n)));
  const auto f32 = x.options().dtype(at::kFloat);
  const at::Tensor bias_f32 = bias.defined() ? bias.to(at::kFloat) : at::Tensor();
  at::Tensor acc = at::empty({block, n}, f32);
  for (int64_t start = 0; start < m; start += block) {
    const int64_t count = std::min(block, m - start);
    at::Tensor part = acc.narrow(0, 0, count);
    if (bias_f32.defined()) part.copy_(bias_f32.expand({count, n}));
    cpuGemm(/*trans_b=*/true, count, n, k, 1.0F,
            rows.data_ptr<c10::BFloat16>() + start * rows.stride(0), rows.stride(0),
            weight.data_ptr<c10::BFloat16>(), k, bias_f32.defined() ? 1.0F : 0.0F,
            part.data_ptr<float>(), n);
    y.narrow(0, start, count).copy_(part);
  }
  return withOutputWidth(y, x, n);
}

}  // namespace

at::Tensor linear(const at::Tensor& x, torch::nn::Linear& layer) {
  const at::Tensor& weight = layer->weight;
  const at::Tensor& bias = layer->bias;
  const at::ScalarType dtype = x.scalar_type();
  if (x.is_cuda() || (dtype != at::kFloat && dtype != at::kBFloat16) ||
      weight.scalar_type() != dtype || (bias.defined() && bias.scalar_type() != dtype) ||
      !weight.is_contiguous() || x.size(-1) != weight.size(1) || x.numel() == 0 ||
      !cpuGemmAvailable()) {
    // Not layer->forward: the C++ frontend's linear is a matmul and a separate bias pass.
    return at::linear(x, weight, bias);
  }
  RECORD_FUNCTION("carve::linear", std::vector<c10::IValue>({}));
  if (dtype == at::kBFloat16) return bf16Linear(x, weight, bias);
  const int64_t k = weight.size(1), n = weight.size(0);
  const at::Tensor rows = rowMatrix(x, k);
  const int64_t m = rows.size(0);
  const bool with_bias = bias.defined();
  at::Tensor y = with_bias ? bias.expand({m, n}).contiguous() : at::empty({m, n}, x.options());
  cpuGemm(/*trans_b=*/true, m, n, k, 1.0F, rows.data_ptr<float>(), rows.stride(0),
          weight.data_ptr<float>(), k, with_bias ? 1.0F : 0.0F, y.data_ptr<float>(), n);
  return withOutputWidth(y, x, n);
}

}  // namespace carve::engine
