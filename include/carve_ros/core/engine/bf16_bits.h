#pragma once

#include <cstdint>
#include <cstring>

namespace carve::engine {

// bf16 as its 16 bits, for the CPU kernels' loops: plain inline bit operations, branch-free, so
// that the loops around them vectorise (cpu_layer_norm.cpp, cpu_softmax.cpp).

inline float bf16BitsToFloat(uint16_t bf16) {
  const uint32_t bits = static_cast<uint32_t>(bf16) << 16;
  float value;
  std::memcpy(&value, &bits, sizeof(value));
  return value;
}

// To nearest even, NaN kept as a quiet NaN: what c10::BFloat16(float) gives.
inline uint16_t floatToBf16Bits(float value) {
  uint32_t bits;
  std::memcpy(&bits, &value, sizeof(bits));
  const uint32_t rounded = (bits + 0x7FFFU + ((bits >> 16) & 1U)) >> 16;
  return static_cast<uint16_t>(value != value ? 0x7FC0U : rounded);
}

}  // namespace carve::engine
