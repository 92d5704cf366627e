#pragma once

#include <cstdint>
#include <vector>  // before OcTreeKey.h, which uses std::vector without it

#include <octomap/OcTreeKey.h>

namespace carve::mapping::internal {

// Two 48-bit encodings of an OcTreeKey (16 bits per axis):
// - packed: k0 | k1 << 16 | k2 << 32, cheap to build, used as the hash-set key;
// - Morton: bits interleaved from the root down, so that sorting groups keys by octree child at
//   every level and a single descent of the tree visits each touched node once.
inline std::uint64_t packKey(const octomap::OcTreeKey& key) {
  return static_cast<std::uint64_t>(key[0]) | (static_cast<std::uint64_t>(key[1]) << 16) |
         (static_cast<std::uint64_t>(key[2]) << 32);
}

inline octomap::OcTreeKey unpackKey(std::uint64_t packed) {
  return octomap::OcTreeKey(static_cast<octomap::key_type>(packed & 0xffff),
                            static_cast<octomap::key_type>((packed >> 16) & 0xffff),
                            static_cast<octomap::key_type>((packed >> 32) & 0xffff));
}

inline std::uint64_t spreadBits3(std::uint64_t x) {  // 16 bits -> every third bit
  x &= 0xffff;
  x = (x | (x << 16)) & 0x0000ff0000ffULL;
  x = (x | (x << 8)) & 0x00f00f00f00fULL;
  x = (x | (x << 4)) & 0x0c30c30c30c3ULL;
  x = (x | (x << 2)) & 0x249249249249ULL;
  return x;
}

inline std::uint64_t compactBits3(std::uint64_t x) {  // inverse of spreadBits3
  x &= 0x249249249249ULL;
  x = (x | (x >> 2)) & 0x0c30c30c30c3ULL;
  x = (x | (x >> 4)) & 0x00f00f00f00fULL;
  x = (x | (x >> 8)) & 0x0000ff0000ffULL;
  x = (x | (x >> 16)) & 0xffffULL;
  return x;
}

// Child index at tree level `level` (0 = leaves) is (code >> 3 * level) & 7, which equals
// octomap::computeChildIdx(key, level).
inline std::uint64_t packedToMorton(std::uint64_t packed) {
  return spreadBits3(packed) | (spreadBits3(packed >> 16) << 1) | (spreadBits3(packed >> 32) << 2);
}

inline octomap::OcTreeKey mortonToKey(std::uint64_t code) {
  return octomap::OcTreeKey(static_cast<octomap::key_type>(compactBits3(code)),
                            static_cast<octomap::key_type>(compactBits3(code >> 1)),
                            static_cast<octomap::key_type>(compactBits3(code >> 2)));
}

}  // namespace carve::mapping::internal
