#pragma once

#include <vector>

namespace carve::geometry {

// Median of the values (average of the two middle ones for an even count). NaN when empty.
double median(std::vector<double> values);
// The same on a buffer it may reorder (no copy: per window on ~50k residuals).
double medianInPlace(std::vector<double>& values);

// The value m minimising sum_i w_i |v_i - m| (lower weighted median; ties at exactly half the
// weight take the midpoint). Non-positive and non-finite weights are ignored; NaN when no
// weight is left. Throws carve::Error when the sizes differ.
double weightedMedian(const std::vector<double>& values, const std::vector<double>& weights);

// Linear-interpolated percentile, p in [0, 100]. NaN when empty.
double percentile(std::vector<double> values, double p);
// The same on a buffer it may reorder (no copy: per frame on ~50k confidences).
double percentileInPlace(std::vector<double>& values, double p);

// Median absolute deviation from the median (unscaled). NaN when empty.
double medianAbsoluteDeviation(const std::vector<double>& values);

}  // namespace carve::geometry
