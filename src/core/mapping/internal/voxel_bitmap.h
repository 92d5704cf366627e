#pragma once

#include <atomic>
#include <cstddef>
#include <cstdint>
#include <memory>
#include <vector>  // before OcTreeKey.h, which uses std::vector without it

#include <octomap/OcTreeKey.h>

namespace carve::mapping::internal {

// One bit per voxel of a key box: the "seen" set of a scan's ray casting. A frame's rays stay
// in the box around its sensor and endpoints (4 m at 5 cm: ~160^3 voxels, 0.5 MB), and
// neighbouring ray steps touch neighbouring bits, so this beats any hash set on cache misses.
// testAndSet may be called from several threads at once.
class VoxelBitmap {
 public:
  enum class Result { kNew, kSeen, kOutside };

  // Covers keys lo..hi (inclusive) per axis; false (and unusable) when that needs more than
  // max_bits bits.
  bool reset(const int lo[3], const int hi[3], std::size_t max_bits) {
    std::size_t bits = 1;
    for (int a = 0; a < 3; ++a) {
      lo_[a] = lo[a];
      dim_[a] = hi[a] - lo[a] + 1;
      if (dim_[a] <= 0) return false;
      bits *= static_cast<std::size_t>(dim_[a]);
      if (bits > max_bits) return false;
    }
    const std::size_t words = (bits + 63) / 64;
    if (words > capacity_) {
      words_.reset(new std::atomic<std::uint64_t>[words]);
      capacity_ = words;
    }
    for (std::size_t i = 0; i < words; ++i) words_[i].store(0, std::memory_order_relaxed);
    return true;
  }

  Result testAndSet(const octomap::OcTreeKey& key) {
    const int x = key[0] - lo_[0], y = key[1] - lo_[1], z = key[2] - lo_[2];
    if (x < 0 || y < 0 || z < 0 || x >= dim_[0] || y >= dim_[1] || z >= dim_[2]) {
      return Result::kOutside;
    }
    const std::size_t bit =
        (static_cast<std::size_t>(z) * dim_[1] + static_cast<std::size_t>(y)) * dim_[0] + x;
    std::atomic<std::uint64_t>& word = words_[bit >> 6];
    const std::uint64_t mask = std::uint64_t{1} << (bit & 63);
    // Most steps revisit a voxel: read before the (costlier) atomic read-modify-write.
    if (word.load(std::memory_order_relaxed) & mask) return Result::kSeen;
    return (word.fetch_or(mask, std::memory_order_relaxed) & mask) ? Result::kSeen : Result::kNew;
  }

 private:
  std::unique_ptr<std::atomic<std::uint64_t>[]> words_;
  std::size_t capacity_ = 0;
  int lo_[3] = {0, 0, 0};
  int dim_[3] = {0, 0, 0};
};

}  // namespace carve::mapping::internal
