#include "carve_ros/core/engine/cpu_softmax.h"

#include <algorithm>
#include <cstring>
#include <vector>

#include "carve_ros/core/engine/bf16_bits.h"
#include "carve_ros/core/engine/lane_sum.h"

#if defined(__x86_64__) && (defined(__clang__) || (defined(__GNUC__) && __GNUC__ >= 9))
#include <immintrin.h>
#define CARVE_SOFTMAX_AVX512 1
#endif

namespace carve::engine {
namespace {

// Cephes' expf coefficients, and the split of ln 2 that keeps the reduction exact.
constexpr float kLog2e = 1.44269504088896341F;
constexpr float kLn2Hi = 0.693359375F;
constexpr float kLn2Lo = -2.12194440e-4F;
constexpr float kP0 = 1.9875691500E-4F, kP1 = 1.3981999507E-3F, kP2 = 8.3334519073E-3F;
constexpr float kP3 = 4.1665795894E-2F, kP4 = 1.6666665459E-1F, kP5 = 5.0000001201E-1F;
constexpr float kMinExponent = -87.0F;

// exp(t) for t <= 0, branch-free so that the loops around it vectorise.
inline float expNonPositive(float t) {
  t = std::max(t, kMinExponent);
  // Round to nearest even by the 1.5 * 2^23 shift: |r| <= ln(2)/2.
  const float fn = (t * kLog2e + 12582912.0F) - 12582912.0F;
  const float r = t - fn * kLn2Hi - fn * kLn2Lo;
  float p = kP0;
  p = p * r + kP1;
  p = p * r + kP2;
  p = p * r + kP3;
  p = p * r + kP4;
  p = p * r + kP5;
  p = p * (r * r) + r + 1.0F;
  const int32_t bits = (static_cast<int32_t>(fn) + 127) * (1 << 23);  // 2^fn
  float power;
  std::memcpy(&power, &bits, sizeof(power));
  return p * power;
}

// The portable kernel's loops are written so that GCC vectorises them per ISA: a plain float
// max or sum over a row does not vectorise without -ffast-math (it would reorder the
// operations), sixteen running lanes do (lane_sum.h).
__attribute__((target_clones("avx512f", "avx2", "default"))) float portableMax(const float* x,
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

// e = exp(x - max) for a row; x and e may be the same. Returns the sum of e. With bf16_out, e is
// also written rounded there (e is then scratch of n floats).
__attribute__((target_clones("avx512f", "avx2", "default"))) float portableExp(const float* x,
                                                                               float max, int64_t n,
                                                                               float* e,
                                                                               uint16_t* bf16_out) {
  for (int64_t i = 0; i < n; ++i) e[i] = expNonPositive(x[i] - max);
  if (bf16_out != nullptr) {
    for (int64_t i = 0; i < n; ++i) bf16_out[i] = floatToBf16Bits(e[i]);
  }
  return laneSum(e, n);
}

#ifdef CARVE_SOFTMAX_AVX512
// GCC 12's AVX-512 headers start some intrinsics from _mm512_undefined_*(), which -Wall reports
// once they are inlined here (GCC bug 105593).
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wuninitialized"
#ifndef __clang__
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"
#endif
#define CARVE_AVX512 __attribute__((target("avx512f,avx512bw,avx512vl")))

CARVE_AVX512 inline __mmask16 tailMask(int64_t left) {
  return static_cast<__mmask16>((1U << left) - 1U);
}

CARVE_AVX512 float avx512Max(const float* x, int64_t n) {
  __m512 max = _mm512_set1_ps(x[0]);
  int64_t i = 0;
  for (; i + 16 <= n; i += 16) max = _mm512_max_ps(max, _mm512_loadu_ps(x + i));
  if (i < n) max = _mm512_max_ps(max, _mm512_mask_loadu_ps(max, tailMask(n - i), x + i));
  return _mm512_reduce_max_ps(max);
}

CARVE_AVX512 inline __m512 avx512ExpNonPositive(__m512 t) {
  t = _mm512_max_ps(t, _mm512_set1_ps(kMinExponent));
  const __m512 fn = _mm512_roundscale_ps(_mm512_mul_ps(t, _mm512_set1_ps(kLog2e)),
                                         _MM_FROUND_TO_NEAREST_INT | _MM_FROUND_NO_EXC);
  __m512 r = _mm512_fnmadd_ps(fn, _mm512_set1_ps(kLn2Hi), t);
  r = _mm512_fnmadd_ps(fn, _mm512_set1_ps(kLn2Lo), r);
  __m512 p = _mm512_set1_ps(kP0);
  p = _mm512_fmadd_ps(p, r, _mm512_set1_ps(kP1));
  p = _mm512_fmadd_ps(p, r, _mm512_set1_ps(kP2));
  p = _mm512_fmadd_ps(p, r, _mm512_set1_ps(kP3));
  p = _mm512_fmadd_ps(p, r, _mm512_set1_ps(kP4));
  p = _mm512_fmadd_ps(p, r, _mm512_set1_ps(kP5));
  p = _mm512_fmadd_ps(p, _mm512_mul_ps(r, r), _mm512_add_ps(r, _mm512_set1_ps(1.0F)));
  return _mm512_scalef_ps(p, fn);
}

// floatToBf16Bits on 16 lanes.
CARVE_AVX512 inline __m256i avx512ToBf16(__m512 x) {
  const __m512i bits = _mm512_castps_si512(x);
  const __m512i odd = _mm512_and_si512(_mm512_srli_epi32(bits, 16), _mm512_set1_epi32(1));
  __m512i rounded = _mm512_srli_epi32(
      _mm512_add_epi32(_mm512_add_epi32(bits, _mm512_set1_epi32(0x7FFF)), odd), 16);
  rounded = _mm512_mask_mov_epi32(rounded, _mm512_cmp_ps_mask(x, x, _CMP_UNORD_Q),
                                  _mm512_set1_epi32(0x7FC0));
  return _mm512_cvtepi32_epi16(rounded);
}

CARVE_AVX512 float avx512Exp(const float* x, float max, int64_t n, float* e_out,
                             uint16_t* bf16_out) {
  const __m512 shift = _mm512_set1_ps(max);
  __m512 sum = _mm512_setzero_ps();
  for (int64_t i = 0; i < n; i += 16) {
    const __mmask16 mask = n - i >= 16 ? static_cast<__mmask16>(0xFFFF) : tailMask(n - i);
    const __m512 e = _mm512_maskz_mov_ps(
        mask, avx512ExpNonPositive(_mm512_sub_ps(_mm512_maskz_loadu_ps(mask, x + i), shift)));
    sum = _mm512_add_ps(sum, e);
    if (e_out != nullptr) _mm512_mask_storeu_ps(e_out + i, mask, e);
    if (bf16_out != nullptr) _mm256_mask_storeu_epi16(bf16_out + i, mask, avx512ToBf16(e));
  }
  return _mm512_reduce_add_ps(sum);
}
#pragma GCC diagnostic pop
#endif

void expRows(const float* x, int64_t rows, int64_t n, float* e_out, uint16_t* bf16_out,
             float* inv_sum, SoftmaxKernel kernel) {
  // kAvx512 asked for on a CPU without it (a test's explicit choice) runs the portable form.
  [[maybe_unused]] const bool avx512 = bestSoftmaxKernel() == SoftmaxKernel::kAvx512;
  std::vector<float> scratch;  // the portable bf16 form's float32 row
  for (int64_t r = 0; r < rows; ++r) {
    const float* row = x + r * n;
    float* e_row = e_out != nullptr ? e_out + r * n : nullptr;
    uint16_t* bf16_row = bf16_out != nullptr ? bf16_out + r * n : nullptr;
    float sum;
#ifdef CARVE_SOFTMAX_AVX512
    if (kernel == SoftmaxKernel::kAvx512 && avx512) {
      sum = avx512Exp(row, avx512Max(row, n), n, e_row, bf16_row);
    } else
#endif
    {
      if (e_row == nullptr) scratch.resize(static_cast<std::size_t>(n));
      sum = portableExp(row, portableMax(row, n), n, e_row != nullptr ? e_row : scratch.data(),
                        bf16_row);
    }
    inv_sum[r] = 1.0F / sum;
  }
}

}  // namespace

SoftmaxKernel bestSoftmaxKernel() {
#ifdef CARVE_SOFTMAX_AVX512
  static const bool avx512 = __builtin_cpu_supports("avx512f") &&
                             __builtin_cpu_supports("avx512bw") &&
                             __builtin_cpu_supports("avx512vl");
  if (avx512) return SoftmaxKernel::kAvx512;
#endif
  return SoftmaxKernel::kPortable;
}

void expRowsInPlace(float* x, int64_t rows, int64_t n, float* inv_sum, SoftmaxKernel kernel) {
  if (n <= 0) return;
  expRows(x, rows, n, x, nullptr, inv_sum, kernel);
}

void expRowsToBf16(const float* x, int64_t rows, int64_t n, c10::BFloat16* y, float* inv_sum,
                   SoftmaxKernel kernel) {
  if (n <= 0) return;
  expRows(x, rows, n, nullptr, reinterpret_cast<uint16_t*>(y), inv_sum, kernel);
}

}  // namespace carve::engine
