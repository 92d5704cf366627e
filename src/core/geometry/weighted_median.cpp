#include "carve_ros/core/geometry/weighted_median.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numeric>
#include <sstream>
#include <utility>

#include "carve_ros/core/common/error.h"

namespace carve::geometry {

namespace {
constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
}  // namespace

double median(std::vector<double> values) { return medianInPlace(values); }

double medianInPlace(std::vector<double>& values) {
  if (values.empty()) return kNaN;
  const std::size_t n = values.size();
  const std::size_t mid = n / 2;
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
