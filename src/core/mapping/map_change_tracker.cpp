#include "carve_ros/core/mapping/map_change_tracker.h"

#include <algorithm>
#include <cmath>

namespace carve::mapping {
namespace {
constexpr int kTreeMaxVal = 32768;
}

void MapChangeTracker::addKeyBox(const octomap::OcTreeKey& min_key,
                                 const octomap::OcTreeKey& max_key, std::size_t num_updates) {
  if (num_updates == 0) return;
  for (int i = 0; i < 3; ++i) {
    if (!has_box_) {
      min_key_[i] = min_key[i];
      max_key_[i] = max_key[i];
    } else {
      min_key_[i] = std::min<int>(min_key_[i], min_key[i]);
      max_key_[i] = std::max<int>(max_key_[i], max_key[i]);
    }
  }
  has_box_ = true;
  num_updates_ += num_updates;
}

void MapChangeTracker::addMetricBox(const Eigen::Vector3d& min_W, const Eigen::Vector3d& max_W) {
  octomap::OcTreeKey lo, hi;
  for (int i = 0; i < 3; ++i) {
    const double a = std::floor(min_W[i] / resolution_m_) + kTreeMaxVal;
    const double b = std::floor(max_W[i] / resolution_m_) + kTreeMaxVal;
    lo[i] = static_cast<octomap::key_type>(std::clamp(a, 0.0, 65535.0));
    hi[i] = static_cast<octomap::key_type>(std::clamp(b, 0.0, 65535.0));
  }
  addKeyBox(lo, hi, 1);
}

void MapChangeTracker::addBlocks(const std::uint64_t* block_codes, std::size_t n) {
  blocks_.insert(blocks_.end(), block_codes, block_codes + n);
}

MapChanges MapChangeTracker::take() {
  MapChanges changes;
  changes.full = full_;
  changes.restructured = restructured_;
  std::sort(blocks_.begin(), blocks_.end());
  blocks_.erase(std::unique(blocks_.begin(), blocks_.end()), blocks_.end());
  changes.blocks.swap(blocks_);
  changes.num_updates = num_updates_;
  if (has_box_) {
    for (int i = 0; i < 3; ++i) {
      changes.min_W[i] = (min_key_[i] - kTreeMaxVal) * resolution_m_;
      changes.max_W[i] = (max_key_[i] - kTreeMaxVal + 1) * resolution_m_;
    }
  }
  full_ = false;
  restructured_ = false;
  has_box_ = false;
  num_updates_ = 0;
  return changes;
}

}  // namespace carve::mapping
