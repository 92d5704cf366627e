#include "carve_ros/core/mapping/keyframe_cloud_store.h"

#include <algorithm>
#include <cmath>
#include <iterator>
#include <limits>
#include <sstream>

#include "carve_ros/core/common/error.h"
#include "carve_ros/core/common/log.h"
#include "internal/flat_key_index.h"

namespace carve::mapping {

std::size_t CompressedCloud::memoryBytes() const {
  return sizeof(*this) + xyz.capacity() * sizeof(xyz[0]) + colors.capacity() * sizeof(Rgb);
}

PointCloud CompressedCloud::decode() const {
  PointCloud cloud;
  cloud.points.resize(xyz.size());
  for (std::size_t i = 0; i < xyz.size(); ++i) {
    cloud.points[i] = Eigen::Vector3f(xyz[i][0], xyz[i][1], xyz[i][2]) * step_m;
  }
  cloud.colors = colors;
  return cloud;
}

std::string KeyframeCloudStore::Config::validate() const {
  std::ostringstream error;
  if (!(voxel_size_m >= 0.0))
    error << "voxel_size_m = " << voxel_size_m << ", expected >= 0";
  else if (!(min_step_m > 0.0))
    error << "min_step_m = " << min_step_m << ", expected > 0";
  else if (max_thin_levels < 0 || max_thin_levels > 16)
    error << "max_thin_levels = " << max_thin_levels << ", expected 0..16";
  return error.str();
}

KeyframeCloudStore::KeyframeCloudStore(const Config& config) : config_(config) {
  const std::string error = config_.validate();
  if (!error.empty()) throw Error("KeyframeCloudStore config: " + error);
}

std::shared_ptr<const CompressedCloud> KeyframeCloudStore::compress(
    const PointCloud& cloud_C, const Eigen::Isometry3d& T_W_C) const {
  const std::string error = cloud_C.validate();
  if (!error.empty()) throw Error("KeyframeCloudStore: " + error);
  const bool colors = config_.keep_colors && cloud_C.hasColors();
  std::vector<Eigen::Vector3f> points;
  std::vector<std::array<float, 3>> color_sums;
  if (config_.voxel_size_m > 0.0) {
    // One centroid (and mean colour) per voxel of the world grid, which nests in the map's
    // voxels when voxel_size_m = resolution / 2^k: then every map voxel that held a point still
    // holds one, and the map integrated from the stored cloud has the same hits.
    internal::FlatKeyIndex voxels;
    std::vector<Eigen::Vector4f> sums;  // x, y, z, count (camera frame)
    const double inv = 1.0 / config_.voxel_size_m;
    const Eigen::Matrix3d R = T_W_C.linear();
    const Eigen::Vector3d t = T_W_C.translation();
    for (std::size_t i = 0; i < cloud_C.size(); ++i) {
      const Eigen::Vector3f& p = cloud_C.points[i];
      if (!p.allFinite()) continue;
      const Eigen::Vector3d q = R * p.cast<double>() + t;
      std::uint64_t code = 0;
      for (int a = 0; a < 3; ++a) {
        const std::int64_t cell = static_cast<std::int64_t>(std::floor(q[a] * inv)) + (1 << 20);
        code |= static_cast<std::uint64_t>(std::clamp<std::int64_t>(cell, 0, (1 << 21) - 1))
                << (21 * a);
      }
      bool inserted = false;
      const std::uint32_t index = voxels.insert(code, &inserted);
      if (inserted) {
        sums.emplace_back(0.0f, 0.0f, 0.0f, 0.0f);
        if (colors) color_sums.push_back({0.0f, 0.0f, 0.0f});
      }
      sums[index] += Eigen::Vector4f(p.x(), p.y(), p.z(), 1.0f);
      if (colors) {
        for (int c = 0; c < 3; ++c) color_sums[index][c] += cloud_C.colors[i][c];
      }
    }
    points.reserve(sums.size());
    for (std::size_t j = 0; j < sums.size(); ++j) {
      points.push_back(sums[j].head<3>() / sums[j][3]);
      if (colors) {
        for (int c = 0; c < 3; ++c) color_sums[j][c] /= sums[j][3];
      }
    }
  } else {
    for (std::size_t i = 0; i < cloud_C.size(); ++i) {
      if (!cloud_C.points[i].allFinite()) continue;
      points.push_back(cloud_C.points[i]);
      if (colors) {
        color_sums.push_back({static_cast<float>(cloud_C.colors[i][0]),
                              static_cast<float>(cloud_C.colors[i][1]),
                              static_cast<float>(cloud_C.colors[i][2])});
      }
    }
  }
  float max_abs = 0.0f;
  for (const auto& p : points) max_abs = std::max(max_abs, p.cwiseAbs().maxCoeff());
  auto out = std::make_shared<CompressedCloud>();
  out->step_m = std::max(static_cast<float>(config_.min_step_m), max_abs / 32767.0f);
  out->xyz.reserve(points.size());
  for (const auto& p : points) {
    std::array<std::int16_t, 3> q;
    for (int a = 0; a < 3; ++a) {
      q[a] =
          static_cast<std::int16_t>(std::clamp(std::lround(p[a] / out->step_m), -32767L, 32767L));
    }
    out->xyz.push_back(q);
  }
  if (colors) {
    out->colors.reserve(color_sums.size());
    for (const auto& c : color_sums) {
      out->colors.push_back({static_cast<std::uint8_t>(std::lround(c[0])),
                             static_cast<std::uint8_t>(std::lround(c[1])),
                             static_cast<std::uint8_t>(std::lround(c[2]))});
    }
  }
  return out;
}

const KeyframeCloudStore::Entry& KeyframeCloudStore::add(KeyframeId id, const PointCloud& cloud_C,
                                                         const Eigen::Isometry3d& T_W_C,
                                                         std::vector<KeyframeId>* dropped) {
  if (contains(id)) {
    throw Error("KeyframeCloudStore: keyframe " + std::to_string(id) +
                " is already stored (move it with updatePoses)");
  }
  return addCompressed(id, compress(cloud_C, T_W_C), T_W_C, dropped);
}

const KeyframeCloudStore::Entry& KeyframeCloudStore::addCompressed(
    KeyframeId id, std::shared_ptr<const CompressedCloud> cloud_C, const Eigen::Isometry3d& T_W_C,
    std::vector<KeyframeId>* dropped) {
  if (contains(id)) {
    throw Error("KeyframeCloudStore: keyframe " + std::to_string(id) +
                " is already stored (move it with updatePoses)");
  }
  if (!cloud_C) throw Error("KeyframeCloudStore: keyframe " + std::to_string(id) + " has no cloud");
  Entry entry{id, T_W_C, std::move(cloud_C), 0};
  total_points_ += entry.cloud_C->size();
  entry_bytes_ += entryBytes(entry);
  order_.push_back(id);
  entries_.emplace(id, std::move(entry));
  if (config_.max_total_points > 0) {
    while (total_points_ > config_.max_total_points && total_points_ > entries_.size()) {
      thin(std::numeric_limits<int>::max());
      CARVE_LOG(kWarn) << "KeyframeCloudStore: over max_total_points = " << config_.max_total_points
                       << ", thinned every stored cloud by half (now " << total_points_
                       << " points)";
    }
  }
  if (config_.max_bytes > 0) enforceByteBudget(id, dropped);
  return entries_.at(id);
}

std::size_t KeyframeCloudStore::entryBytes(const Entry& entry) {
  // The map node (tree links + colour) and the shared_ptr control block beside the entry.
  constexpr std::size_t kNodeOverheadBytes = 48;
  return sizeof(Entry) + kNodeOverheadBytes + entry.cloud_C->memoryBytes();
}

void KeyframeCloudStore::thin(int max_level) {
  for (auto& [id, entry] : entries_) {
    if (entry.thin_level >= max_level) continue;
    const auto& src = *entry.cloud_C;
    auto thin = std::make_shared<CompressedCloud>();
    thin->step_m = src.step_m;
    thin->xyz.reserve((src.size() + 1) / 2);
    if (!src.colors.empty()) thin->colors.reserve((src.size() + 1) / 2);
    for (std::size_t i = 0; i < src.size(); i += 2) {
      thin->xyz.push_back(src.xyz[i]);
      if (!src.colors.empty()) thin->colors.push_back(src.colors[i]);
    }
    total_points_ -= src.size();
    entry_bytes_ -= entryBytes(entry);
    total_points_ += thin->size();
    entry.cloud_C = std::move(thin);
    entry_bytes_ += entryBytes(entry);
    if (entry.thin_level < std::numeric_limits<int>::max()) ++entry.thin_level;
  }
  ++thinnings_;
}

void KeyframeCloudStore::enforceByteBudget(KeyframeId newest, std::vector<KeyframeId>* dropped) {
  const std::uint64_t dropped_before = dropped_;
  const std::size_t thinnings_before = thinnings_;
  while (memoryBytes() > config_.max_bytes) {
    const bool thinnable = std::any_of(entries_.begin(), entries_.end(), [&](const auto& item) {
      return item.second.thin_level < config_.max_thin_levels && item.second.cloud_C->size() > 1;
    });
    if (thinnable) {
      thin(config_.max_thin_levels);
    } else if (entries_.size() > 1 && order_.front() != newest) {
      dropOldest(dropped);
    } else {
      break;  // only the entry just added is left: it is kept
    }
  }
  // Thinning is routine once the budget is reached (every new cloud is halved to the floor):
  // log the first time only, and every drop batch at debug level.
  if (thinnings_ > thinnings_before && thinnings_before == 0) {
    CARVE_LOG(kInfo) << "KeyframeCloudStore: reached max_bytes = " << config_.max_bytes
                     << ", halving clouds (at most " << config_.max_thin_levels
                     << " times each), then dropping the oldest keyframes";
  }
  if (dropped_ > dropped_before) {
    CARVE_LOG(kDebug) << "KeyframeCloudStore: dropped " << dropped_ - dropped_before
                      << " oldest keyframes for max_bytes = " << config_.max_bytes << " ("
                      << dropped_ << " in all)";
  }
}

void KeyframeCloudStore::dropOldest(std::vector<KeyframeId>* dropped) {
  const KeyframeId id = order_.front();
  order_.pop_front();
  const auto it = entries_.find(id);
  total_points_ -= it->second.cloud_C->size();
  entry_bytes_ -= entryBytes(it->second);
  entries_.erase(it);
  ++dropped_;
  noteDropped(id);
  if (dropped) dropped->push_back(id);
}

void KeyframeCloudStore::noteDropped(KeyframeId id) {
  // Ranges [first, last] of dropped ids with no stored id inside; merged with a neighbour
  // when no stored id lies between them (for increasing ids: one range).
  const auto nothingStoredBetween = [this](KeyframeId a, KeyframeId b) {  // open (a, b)
    const auto it = entries_.upper_bound(a);
    return it == entries_.end() || it->first >= b;
  };
  auto next = dropped_ranges_.upper_bound(id);
  if (next != dropped_ranges_.begin()) {
    auto prev = std::prev(next);
    if (prev->second >= id) return;  // already inside
    if (nothingStoredBetween(prev->second, id)) {
      prev->second = id;
      if (next != dropped_ranges_.end() && nothingStoredBetween(id, next->first)) {
        prev->second = next->second;
        dropped_ranges_.erase(next);
      }
      return;
    }
  }
  if (next != dropped_ranges_.end() && nothingStoredBetween(id, next->first)) {
    const KeyframeId last = next->second;
    dropped_ranges_.erase(next);
    dropped_ranges_.emplace(id, last);
    return;
  }
  dropped_ranges_.emplace(id, id);
}

bool KeyframeCloudStore::wasDropped(KeyframeId id) const {
  if (contains(id)) return false;
  auto next = dropped_ranges_.upper_bound(id);
  if (next == dropped_ranges_.begin()) return false;
  return std::prev(next)->second >= id;
}

KeyframeStoreStats KeyframeCloudStore::stats() const {
  KeyframeStoreStats s;
  s.entries = entries_.size();
  s.points = total_points_;
  s.bytes = memoryBytes();
  s.max_bytes = config_.max_bytes;
  s.dropped = dropped_;
  s.thinnings = thinnings_;
  return s;
}

void KeyframeCloudStore::setPose(KeyframeId id, const Eigen::Isometry3d& T_W_C) {
  auto it = entries_.find(id);
  if (it == entries_.end()) {
    throw Error("KeyframeCloudStore: no keyframe " + std::to_string(id) + " to move");
  }
  it->second.T_W_C = T_W_C;
}

const KeyframeCloudStore::Entry& KeyframeCloudStore::get(KeyframeId id) const {
  auto it = entries_.find(id);
  if (it == entries_.end()) throw Error("KeyframeCloudStore: no keyframe " + std::to_string(id));
  return it->second;
}

void KeyframeCloudStore::clear() {
  entries_.clear();
  order_.clear();
  dropped_ranges_.clear();
  total_points_ = 0;
  entry_bytes_ = 0;
}

std::vector<KeyframeCloudStore::Entry> KeyframeCloudStore::snapshot() const {
  std::vector<Entry> out;
  out.reserve(order_.size());
  for (KeyframeId id : order_) out.push_back(entries_.at(id));
  return out;
}

std::size_t KeyframeCloudStore::memoryBytes() const {
  return entry_bytes_ + order_.size() * sizeof(KeyframeId) +
         dropped_ranges_.size() * (2 * sizeof(KeyframeId) + 48);
}

}  // namespace carve::mapping
