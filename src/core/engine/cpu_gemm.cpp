#include "carve_ros/core/engine/cpu_gemm.h"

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

at::Tensor linear(const at::Tensor& x, torch::nn::Linear& layer) {
  const at::Tensor& weight = layer->weight;
  const at::Tensor& bias = layer->bias;
  if (x.is_cuda() || x.scalar_type() != at::kFloat || weight.scalar_type() != at::kFloat ||
      !weight.is_contiguous() || x.size(-1) != weight.size(1) || x.numel() == 0 ||
      !cpuGemmAvailable()) {
    // Not layer->forward: the C++ frontend's linear is a matmul and a separate bias pass.
    return at::linear(x, weight, bias);
  }
  RECORD_FUNCTION("carve::linear", std::vector<c10::IValue>({}));
  const int64_t k = weight.size(1), n = weight.size(0);
  at::Tensor rows = x.reshape({-1, k});
  if (rows.stride(1) != 1 || rows.stride(0) < k) rows = rows.contiguous();
  const int64_t m = rows.size(0);
  const bool with_bias = bias.defined();
  at::Tensor y = with_bias ? bias.expand({m, n}).contiguous() : at::empty({m, n}, x.options());
  cpuGemm(/*trans_b=*/true, m, n, k, 1.0F, rows.data_ptr<float>(), rows.stride(0),
          weight.data_ptr<float>(), k, with_bias ? 1.0F : 0.0F, y.data_ptr<float>(), n);
  std::vector<int64_t> shape(x.sizes().begin(), x.sizes().end());
  shape.back() = n;
  return y.view(shape);
}

}  // namespace carve::engine
