#include "carve_ros/core/geometry/weighted_median.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numeric>
#include <sstream>
#include <utility>

#include "carve_ros/core/common/error.h"
#include "carve_ros/core/geometry/order_statistics.h"

namespace carve::geometry {

namespace {
constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
// Below this many values nth_element is as fast as bucketing.
constexpr std::size_t kSelectFrom = 1024;
}  // namespace

double median(std::vector<double> values) { return medianInPlace(values); }

double medianInPlace(std::vector<double>& values) {
  if (values.empty()) return kNaN;
  const std::size_t n = values.size();
  const std::size_t mid = n / 2;
  if (n > kSelectFrom) {
    // By bucketed selection (the same value, a few linear passes instead of nth_element's
    // ~0.5 ms on a window's ~50k residuals); non-finite values and zero results as below.
    double lo = std::numeric_limits<double>::infinity(), hi = -lo;
    bool finite = true;
    for (const double v : values) {
      lo = std::min(lo, v);
      hi = std::max(hi, v);
      finite = finite && std::isfinite(v);
    }
    thread_local SelectBuffers<double> buffers;  // per thread, as large as its largest input
    double lower = 0.0, upper = 0.0;
    const std::size_t k = n % 2 == 1 ? mid : mid - 1;
    if (finite && selectPair(values.data(), n, k, lo, hi, &buffers, &lower, &upper)) {
      return n % 2 == 1 ? lower : 0.5 * (lower + upper);
    }
  }
  std::nth_element(values.begin(), values.begin() + mid, values.end());
  const double upper = values[mid];
  if (n % 2 == 1) return upper;
  const double lower = *std::max_element(values.begin(), values.begin() + mid);
  return 0.5 * (lower + upper);
}

double weightedMedian(const std::vector<double>& values, const std::vector<double>& weights) {
  if (values.size() != weights.size()) {
    std::ostringstream why;
    why << "weightedMedian: expected as many weights as values, got " << weights.size() << " and "
        << values.size();
    throw Error(why.str());
  }
  std::vector<std::pair<double, double>> items;
  items.reserve(values.size());
  double total = 0.0;
  for (std::size_t i = 0; i < values.size(); ++i) {
    const double w = weights[i];
    if (!(w > 0.0) || !std::isfinite(w) || !std::isfinite(values[i])) continue;
    items.emplace_back(values[i], w);
    total += w;
  }
  if (items.empty()) return kNaN;
  std::sort(items.begin(), items.end());
  const double half = 0.5 * total;
  double acc = 0.0;
  for (std::size_t i = 0; i < items.size(); ++i) {
    acc += items[i].second;
    // Exactly half the weight below: every point between this and the next minimises.
    if (std::abs(acc - half) <= 1e-12 * total && i + 1 < items.size()) {
      return 0.5 * (items[i].first + items[i + 1].first);
    }
    if (acc > half) return items[i].first;
  }
  return items.back().first;
}

double percentile(std::vector<double> values, double p) { return percentileInPlace(values, p); }

double percentileInPlace(std::vector<double>& values, double p) {
  if (values.empty()) return kNaN;
  p = std::clamp(p, 0.0, 100.0);
  const double pos = p / 100.0 * static_cast<double>(values.size() - 1);
  const std::size_t lo = static_cast<std::size_t>(std::floor(pos));
  // Selection, not a full sort: this runs per frame on ~50k confidences.
  std::nth_element(values.begin(), values.begin() + lo, values.end());
  const double low = values[lo];
  if (lo + 1 >= values.size()) return low;
  const double high = *std::min_element(values.begin() + lo + 1, values.end());
  const double f = pos - static_cast<double>(lo);
  return low * (1.0 - f) + high * f;
}

double medianAbsoluteDeviation(const std::vector<double>& values) {
  if (values.empty()) return kNaN;
  const double m = median(values);
  std::vector<double> dev(values.size());
  std::transform(values.begin(), values.end(), dev.begin(),
                 [m](double v) { return std::abs(v - m); });
  return median(std::move(dev));
}

}  // namespace carve::geometry
