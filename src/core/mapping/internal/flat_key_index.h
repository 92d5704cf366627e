#pragma once

#include <algorithm>
#include <cstdint>
#include <vector>

namespace carve::mapping::internal {

// An open-addressing hash index of 48-bit voxel codes: maps each distinct code to a dense index
// in insertion order. Much faster than std::unordered_set<OcTreeKey> (octomap's KeySet) for the
// millions of ray keys per frame, and clear() keeps the memory, so per-frame sets don't allocate.
class FlatKeyIndex {
 public:
  static constexpr std::uint32_t kAbsent = 0xffffffffu;

  FlatKeyIndex() { rehash(1024); }

  // The dense index of `code`, inserting it when new (`inserted` says which).
  std::uint32_t insert(std::uint64_t code, bool* inserted = nullptr) {
    if ((keys_.size() + 1) * 2 > slots_.size()) rehash(slots_.size() * 2);
    std::size_t slot = hash(code);
    while (true) {
      Slot& s = slots_[slot];
      if (s.index == kAbsent) {
        s.code = code;
        s.index = static_cast<std::uint32_t>(keys_.size());
        keys_.push_back(code);
        if (inserted) *inserted = true;
        return s.index;
      }
      if (s.code == code) {
        if (inserted) *inserted = false;
        return s.index;
      }
      slot = (slot + 1) & mask_;
    }
  }

  std::uint32_t find(std::uint64_t code) const {
    std::size_t slot = hash(code);
    while (true) {
      const Slot& s = slots_[slot];
      if (s.index == kAbsent) return kAbsent;
      if (s.code == code) return s.index;
      slot = (slot + 1) & mask_;
    }
  }

  bool contains(std::uint64_t code) const { return find(code) != kAbsent; }

  void clear() {
    if (keys_.empty()) return;
    for (Slot& s : slots_) s.index = kAbsent;
    keys_.clear();
  }

  // Distinct codes in insertion order.
  const std::vector<std::uint64_t>& keys() const { return keys_; }
  std::size_t size() const { return keys_.size(); }

 private:
  struct Slot {
    std::uint64_t code = 0;
    std::uint32_t index = kAbsent;
  };

  std::size_t hash(std::uint64_t code) const {
    return static_cast<std::size_t>((code * 0x9E3779B97F4A7C15ULL) >> shift_);
  }

  void rehash(std::size_t capacity) {
    slots_.assign(capacity, Slot{});
    mask_ = capacity - 1;
    shift_ = 64;
    for (std::size_t c = capacity; c > 1; c >>= 1) --shift_;
    for (std::uint32_t i = 0; i < keys_.size(); ++i) {
      std::size_t slot = hash(keys_[i]);
      while (slots_[slot].index != kAbsent) slot = (slot + 1) & mask_;
      slots_[slot] = Slot{keys_[i], i};
    }
  }

  std::vector<Slot> slots_;
  std::vector<std::uint64_t> keys_;
  std::size_t mask_ = 0;
  int shift_ = 64;
};

}  // namespace carve::mapping::internal

namespace carve::mapping::internal {

// The set-only variant for the ray keys (millions of inserts per frame, mostly repeats): 8-byte
// slots with an all-ones sentinel (no packed key or Morton code reaches it), distinct keys kept
// in insertion order.
class FlatKeySet {
 public:
  static constexpr std::uint64_t kEmpty = ~std::uint64_t{0};

  FlatKeySet() { rehash(1024); }

  void insert(std::uint64_t code) {
    std::size_t slot = hash(code);
    while (true) {
      std::uint64_t& s = slots_[slot];
      if (s == code) return;
      if (s == kEmpty) {
        s = code;
        keys_.push_back(code);
        if (keys_.size() * 2 > slots_.size()) rehash(slots_.size() * 2);
        return;
      }
      slot = (slot + 1) & mask_;
    }
  }

  void clear() {
    if (keys_.empty()) return;
    std::fill(slots_.begin(), slots_.end(), kEmpty);
    keys_.clear();
  }

  const std::vector<std::uint64_t>& keys() const { return keys_; }
  std::size_t size() const { return keys_.size(); }

 private:
  std::size_t hash(std::uint64_t code) const {
    return static_cast<std::size_t>((code * 0x9E3779B97F4A7C15ULL) >> shift_);
  }

  void rehash(std::size_t capacity) {
    slots_.assign(capacity, kEmpty);
    mask_ = capacity - 1;
    shift_ = 64;
    for (std::size_t c = capacity; c > 1; c >>= 1) --shift_;
    for (std::uint64_t code : keys_) {
      std::size_t slot = hash(code);
      while (slots_[slot] != kEmpty) slot = (slot + 1) & mask_;
      slots_[slot] = code;
    }
  }

  std::vector<std::uint64_t> slots_;
  std::vector<std::uint64_t> keys_;
  std::size_t mask_ = 0;
  int shift_ = 64;
};

}  // namespace carve::mapping::internal
