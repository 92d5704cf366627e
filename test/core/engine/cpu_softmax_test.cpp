#include "carve_ros/core/engine/cpu_softmax.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <random>
#include <vector>

namespace carve::engine {
namespace {

std::vector<float> randomScores(int64_t rows, int64_t n, unsigned seed) {
  std::mt19937 rng(seed);
  std::normal_distribution<float> score(0.0F, 8.0F);  // spreads past exp's -87 floor
  std::vector<float> x(static_cast<std::size_t>(rows * n));
  for (float& v : x) v = score(rng);
  return x;
}

uint16_t bits(c10::BFloat16 x) {
  uint16_t b;
  std::memcpy(&b, &x, sizeof(b));
  return b;
}

// Each kernel against double-precision exp(x - max) and its sum; lengths straddle the 16-lane
// vectors (tails of 1, 15 and 0 lanes) and include attention's 1041 and 2082 keys.
TEST(CpuSoftmax, BothKernelsAreTheUnnormalisedSoftmaxInFloat32) {
  for (const SoftmaxKernel kernel : {SoftmaxKernel::kPortable, bestSoftmaxKernel()}) {
    for (const int64_t n : {1, 15, 16, 17, 100, 1041, 2082}) {
      const int64_t rows = 3;
      const std::vector<float> x = randomScores(rows, n, static_cast<unsigned>(n));
      std::vector<float> e = x, inv_sum(rows);
      expRowsInPlace(e.data(), rows, n, inv_sum.data(), kernel);
      for (int64_t r = 0; r < rows; ++r) {
        float max = x[r * n];
        double sum = 0.0;
        for (int64_t i = 0; i < n; ++i) max = std::max(max, x[r * n + i]);
        for (int64_t i = 0; i < n; ++i) {
          // x - max in float32 as the kernels take it: the error left is the polynomial's.
          const double want = std::exp(double{x[r * n + i] - max});
          sum += want;
          // Below e^-87 the kernels return 2^-126 (nothing next to the row's maximum of 1).
          if (want < 1e-37) {
            EXPECT_LE(e[r * n + i], 1.2e-38F);
          } else {
            EXPECT_NEAR(e[r * n + i], want, 3e-7 * want) << "n " << n << " i " << i;
          }
        }
        EXPECT_NEAR(inv_sum[r], 1.0 / sum, 1e-5 / sum) << "n " << n;  // float32 sums
      }
    }
  }
}

// The bf16 form writes the float32 kernel's values rounded to nearest even, and the same sums.
TEST(CpuSoftmax, Bfloat16FormIsTheFloat32OneRounded) {
  for (const SoftmaxKernel kernel : {SoftmaxKernel::kPortable, bestSoftmaxKernel()}) {
    const int64_t rows = 4, n = 1041;
    const std::vector<float> x = randomScores(rows, n, 11);
    std::vector<float> e = x, inv_sum(rows), inv_sum_bf16(rows);
    expRowsInPlace(e.data(), rows, n, inv_sum.data(), kernel);
    std::vector<c10::BFloat16> y(x.size());
    const std::vector<float> x_before = x;
    expRowsToBf16(x.data(), rows, n, y.data(), inv_sum_bf16.data(), kernel);
    EXPECT_EQ(x, x_before);  // the input stays
    for (std::size_t i = 0; i < x.size(); ++i) {
      ASSERT_EQ(bits(y[i]), bits(c10::BFloat16(e[i]))) << i;
    }
    for (int64_t r = 0; r < rows; ++r) EXPECT_FLOAT_EQ(inv_sum_bf16[r], inv_sum[r]);
  }
}

TEST(CpuSoftmax, KernelsAgree) {
  if (bestSoftmaxKernel() != SoftmaxKernel::kAvx512) {
    GTEST_SKIP() << "this CPU has no AVX-512 (F, BW, VL): only the portable kernel runs";
  }
  const int64_t rows = 8, n = 2082;
  const std::vector<float> x = randomScores(rows, n, 5);
  std::vector<float> a = x, b = x, inv_a(rows), inv_b(rows);
  expRowsInPlace(a.data(), rows, n, inv_a.data(), SoftmaxKernel::kPortable);
  expRowsInPlace(b.data(), rows, n, inv_b.data(), SoftmaxKernel::kAvx512);
  for (std::size_t i = 0; i < a.size(); ++i) EXPECT_NEAR(a[i], b[i], 2.5e-7F * a[i]) << i;
  // The sums add in different orders (16 lanes, or as the compiler vectorised the loop).
  for (int64_t r = 0; r < rows; ++r) EXPECT_NEAR(inv_a[r], inv_b[r], 1e-5F * inv_a[r]);
}

}  // namespace
}  // namespace carve::engine
