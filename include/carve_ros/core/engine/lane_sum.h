#pragma once

#include <cstdint>

namespace carve::engine {

// sum over i < n of f(x[i]), in 16 running lanes: a plain float sum does not vectorise without
// -ffast-math (the compiler may not reorder it), sixteen independent ones do, inside the
// per-ISA clones of the CPU kernels that inline this (cpu_softmax.cpp, cpu_layer_norm.cpp).
template <typename F>
inline float laneSum(const float* x, int64_t n, F f) {
  constexpr int kLanes = 16;
  float lanes[kLanes] = {};
  int64_t i = 0;
  for (; i + kLanes <= n; i += kLanes) {
    for (int l = 0; l < kLanes; ++l) lanes[l] += f(x[i + l]);
  }
  float sum = 0.0F;
  for (; i < n; ++i) sum += f(x[i]);
  for (const float lane : lanes) sum += lane;
  return sum;
}

inline float laneSum(const float* x, int64_t n) {
  return laneSum(x, n, [](float v) { return v; });
}

}  // namespace carve::engine
