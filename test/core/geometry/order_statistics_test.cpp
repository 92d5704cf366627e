#include "carve_ros/core/geometry/order_statistics.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <random>
#include <vector>

#include <gtest/gtest.h>

namespace carve::geometry {
namespace {

// What selectPair() replaces: nth_element at k, then the least value after it.
template <typename T>
std::pair<T, T> nthElementPair(std::vector<T> v, std::size_t k) {
  std::nth_element(v.begin(), v.begin() + k, v.end());
  const T high = k + 1 < v.size() ? *std::min_element(v.begin() + k + 1, v.end())
                                  : std::numeric_limits<T>::infinity();
  return {v[k], high};
}

template <typename T>
bool sameBits(T a, T b) {
  return std::memcmp(&a, &b, sizeof(T)) == 0;
}

template <typename T>
void expectSameAsNthElement(const std::vector<T>& values, std::size_t k,
                            SelectBuffers<T>* buffers) {
  const T lo = *std::min_element(values.begin(), values.end());
  const T hi = *std::max_element(values.begin(), values.end());
  const std::vector<T> before = values;
  T low = 0, high = 0;
  ASSERT_TRUE(selectPair(values.data(), values.size(), k, lo, hi, buffers, &low, &high));
  const auto expected = nthElementPair(values, k);
  EXPECT_TRUE(sameBits(low, expected.first))
      << "k " << k << ": " << low << " vs " << expected.first;
  EXPECT_TRUE(sameBits(high, expected.second))
      << "k " << k << ": " << high << " vs " << expected.second;
  EXPECT_EQ(values, before);  // not modified
}

TEST(SelectPair, EqualsNthElementOnSkewedTiedAndTinyInputs) {
  std::mt19937 rng(5);
  SelectBuffers<float> fbuf;
  SelectBuffers<double> dbuf;
  for (int trial = 0; trial < 40; ++trial) {
    const std::size_t n = std::vector<std::size_t>{1, 2, 3, 255, 256, 257, 5000, 50000}[trial % 8];
    std::vector<float> f(n);
    std::exponential_distribution<float> tail(0.5f);
    std::uniform_int_distribution<int> level(1, 6);
    for (std::size_t i = 0; i < n; ++i) {
      // Confidence-like: 1 + a long tail; every third trial heavy ties (a few levels only).
      f[i] = trial % 3 == 0 ? static_cast<float>(level(rng)) : std::exp(tail(rng));
    }
    if (trial % 5 == 1 && n > 10) f[3] = 3e38f;   // one huge outlier stretches the buckets
    if (trial % 7 == 2 && n > 10) f[5] = -3e38f;  // a range beyond float: plain selection
    std::vector<double> d(f.begin(), f.end());
    for (double& x : d) x = x * 1.000000001 - 0.5;  // doubles that are no floats, some negative
    for (const std::size_t k : {std::size_t{0}, n / 10, n / 2 - (n > 1 ? 1 : 0), n / 2, n - 1}) {
      expectSameAsNthElement(f, std::min(k, n - 1), &fbuf);
      expectSameAsNthElement(d, std::min(k, n - 1), &dbuf);
    }
  }
}

TEST(SelectPair, DeclinesZerosWhoseSignNthElementWouldChoose) {
  std::vector<float> v(1000, 1.0f);
  for (int i = 0; i < 500; ++i) v[i] = i % 2 ? 0.0f : -0.0f;
  SelectBuffers<float> buffers;
  float low = 1, high = 1;
  EXPECT_FALSE(selectPair(v.data(), v.size(), 100, -0.0f, 1.0f, &buffers, &low, &high));
  EXPECT_EQ(low, 0.0f);
  EXPECT_TRUE(selectPair(v.data(), v.size(), 700, -0.0f, 1.0f, &buffers, &low, &high));
  EXPECT_EQ(low, 1.0f);
  EXPECT_EQ(high, 1.0f);
}

}  // namespace
}  // namespace carve::geometry
