#pragma once

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <limits>
#include <vector>

namespace carve::geometry {

// selectPair()'s buffers, reused from call to call.
template <typename T>
struct SelectBuffers {
  std::vector<T> scratch[2];
  std::vector<std::uint16_t> bucket;
  std::vector<std::uint32_t> histogram;
};

// The k-th smallest of values[0, n) (0-based, k < n) and the least value after it in order (the
// (k+1)-th; +inf when k is the last): what std::nth_element at k and then std::min_element over
// the rest give, for finite values whose minimum and maximum are lo and hi. Found by bucketing
// on value (monotone, so the k-th lies in a known bucket) until few candidates are left: a few
// linear passes where nth_element costs ~0.5 ms on the ~50k values of a frame or window. Equal
// values have equal bits except -0 and +0, where which one nth_element would return is not
// reproduced: then (either result a zero) it returns false and the caller selects as before.
// values is not modified.
template <typename T>
bool selectPair(const T* values, std::size_t n, std::size_t k, T lo, T hi,
                SelectBuffers<T>* buffers, T* low, T* high) {
  constexpr int kBuckets = 1024;
  constexpr std::size_t kFew = 256;
  constexpr T kInf = std::numeric_limits<T>::infinity();
  const T* data = values;
  T above = kInf;  // the least value above the current candidates
  std::vector<std::uint16_t>& bucket = buffers->bucket;
  std::vector<std::uint32_t>& histogram = buffers->histogram;
  int next = 0;  // the scratch buffer the next candidates go to
  while (n > kFew && lo < hi) {
    const T scale = static_cast<T>(kBuckets) / (hi - lo);
    if (!(scale > 0) || !std::isfinite(scale)) break;  // a range beyond T: select below
    bucket.resize(n);
    for (std::size_t i = 0; i < n; ++i) {
      bucket[i] = static_cast<std::uint16_t>(
          std::min(kBuckets - 1, static_cast<int>((data[i] - lo) * scale)));
    }
    histogram.assign(kBuckets, 0);
    for (std::size_t i = 0; i < n; ++i) ++histogram[bucket[i]];
    std::size_t before = 0;
    int b = 0;
    while (before + histogram[b] <= k) before += histogram[b++];
    const std::size_t count = histogram[b];
    if (count == n) break;  // no progress; cannot happen while lo < hi (lo and hi part)
    if (k + 1 == before + count) {
      // The (k+1)-th is the least of the next non-empty bucket.
      int b2 = b + 1;
      while (b2 < kBuckets && histogram[b2] == 0) ++b2;
      if (b2 < kBuckets) {
        T least = kInf;
        for (std::size_t i = 0; i < n; ++i) {
          if (bucket[i] == b2) least = std::min(least, data[i]);
        }
        above = least;
      }
    }
    std::vector<T>& out = buffers->scratch[next];
    out.resize(count);
    std::size_t j = 0;
    T next_lo = kInf, next_hi = -kInf;
    for (std::size_t i = 0; i < n && j < count; ++i) {
      if (bucket[i] != b) continue;
      out[j++] = data[i];
      next_lo = std::min(next_lo, data[i]);
      next_hi = std::max(next_hi, data[i]);
    }
    data = out.data();
    n = count;
    k -= before;
    lo = next_lo;
    hi = next_hi;
    next = 1 - next;
  }
  if (lo == hi) {
    *low = lo;
    *high = k + 1 < n ? lo : above;
  } else {
    std::vector<T>& rest = buffers->scratch[next];
    if (data != rest.data()) rest.assign(data, data + n);
    std::nth_element(rest.begin(), rest.begin() + k, rest.end());
    *low = rest[k];
    *high = k + 1 < n ? *std::min_element(rest.begin() + k + 1, rest.end()) : above;
  }
  return *low != 0 && *high != 0;
}

}  // namespace carve::geometry
