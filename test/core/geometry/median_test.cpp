#include <algorithm>
#include <cmath>
#include <limits>
#include <random>
#include <vector>

#include <gtest/gtest.h>

#include "carve_ros/core/geometry/weighted_median.h"

namespace carve::geometry {
namespace {

// The textbook median: sort, take the middle one or the mean of the middle two.
double sortedMedian(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  const std::size_t n = v.size();
  return n % 2 == 1 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}

// Large inputs take the bucketed selection; its result must be the sorted median's bits.
TEST(MedianInPlace, LargeInputsGiveExactlyTheSortedMedian) {
  std::mt19937 rng(7);
  std::lognormal_distribution<double> heavy(0.0, 2.0);
  std::uniform_int_distribution<int> few(0, 9);
  for (const std::size_t n : {1025u, 1026u, 4097u, 50000u, 50001u}) {
    std::vector<double> residuals(n), ties(n), signs(n);
    for (std::size_t i = 0; i < n; ++i) {
      residuals[i] = heavy(rng);           // residual-like: positive, long tail
      ties[i] = 0.25 * few(rng);           // many equal values
      signs[i] = heavy(rng) - heavy(rng);  // both signs
    }
    for (const auto& values : {residuals, ties, signs}) {
      std::vector<double> buffer = values;
      const double expected = sortedMedian(values);
      const double got = medianInPlace(buffer);
      EXPECT_EQ(got, expected) << "n = " << n;
    }
  }
}

TEST(MedianInPlace, NonFiniteValuesAndZerosFallBackToTheSameAnswer) {
  std::mt19937 rng(3);
  std::normal_distribution<double> noise(0.0, 1.0);
  std::vector<double> values(3001);
  for (double& v : values) v = noise(rng);
  values[10] = std::numeric_limits<double>::infinity();
  values[20] = -std::numeric_limits<double>::infinity();
  std::vector<double> buffer = values;
  EXPECT_EQ(medianInPlace(buffer), sortedMedian(values));
  std::vector<double> zeros(2000, 0.0);
  zeros[0] = 1.0;
  EXPECT_EQ(medianInPlace(zeros), 0.0);
}

}  // namespace
}  // namespace carve::geometry
