#pragma once

#include <cstdint>

#include <c10/util/BFloat16.h>

namespace carve::engine {

// The softmax of the CPU attention (attention.cpp), on a tile of scores [rows, n] with leading
// dimension n, in float32: per row r, e = exp(x - max_r), inv_sum[r] = 1 / sum(e). The
// exponentials are left unnormalised: the attention divides its output rows by the sums
// instead (n divisions per row become head_dim).
//
// Two implementations of the same arithmetic: AVX-512 intrinsics where the CPU has them, and a
// portable form that compilers vectorise less well (on this machine's Zen 5 its max runs 5x and
// its exp 1.5x slower). Both use Cephes' expf polynomial (relative error ~1e-7 on [-87, 0];
// below -87 the value is 2^-126, nothing next to the row's 1) and round to bf16 to nearest even.
enum class SoftmaxKernel { kPortable, kAvx512 };

// kAvx512 when this CPU (and the compiler that built this file) has AVX-512 F, BW and VL,
// else kPortable.
SoftmaxKernel bestSoftmaxKernel();

// x = e in place.
void expRowsInPlace(float* x, int64_t rows, int64_t n, float* inv_sum,
                    SoftmaxKernel kernel = bestSoftmaxKernel());

// y = e rounded to bf16 (leading dimension n), x unchanged: one pass where rounding the
// float32 result would take a second one. inv_sum is that of the float32 e.
void expRowsToBf16(const float* x, int64_t rows, int64_t n, c10::BFloat16* y, float* inv_sum,
                   SoftmaxKernel kernel = bestSoftmaxKernel());

}  // namespace carve::engine
