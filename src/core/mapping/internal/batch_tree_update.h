#pragma once

#include <cstddef>
#include <cstdint>
#include <type_traits>
#include <vector>

#include <octomap/ColorOcTree.h>
#include <octomap/OcTree.h>

#include "carve_ros/core/common/point_cloud.h"
#include "internal/voxel_code.h"

namespace carve::mapping::internal {

// Applies one log-odds update to many leaves in one descent of the tree. The codes are sorted,
// distinct Morton codes (voxel_code.h), so each touched node is visited once instead of once per
// key from the root. Per key the result equals OccupancyOcTreeBase::updateNode(key, update,
// lazy_eval=true): same node creation, same expansion of pruned nodes, same early abort on a
// pruned node already clamped in the update's direction. Inner nodes are left stale, like
// octomap's lazy mode; updateInner() then fixes them along the touched paths only.
template <class NODE>
class BatchTreeUpdate {
 public:
  using Tree = octomap::OccupancyOcTreeBase<NODE>;
  static constexpr unsigned kDepth = 16;

  explicit BatchTreeUpdate(Tree* tree) : tree_(tree) {}

  // From now on, apply() appends code >> shift for every leaf it creates or whose log-odds or
  // colour it changes (consecutive repeats collapsed; null = no recording).
  void recordChanges(std::vector<std::uint64_t>* changed, unsigned shift) {
    changed_ = changed;
    changed_shift_ = shift;
  }

  // `colors` (may be null) is parallel to `codes`: averaged into ColorOcTree leaves like
  // ColorOcTree::averageNodeColor.
  void apply(const std::uint64_t* codes, std::size_t n, float log_odds_update,
             const Rgb* colors = nullptr) {
    if (n == 0) return;
    update_ = log_odds_update;
    colors_base_ = colors;
    codes_base_ = codes;
    if (tree_->getRoot() == nullptr) {
      // Only octomap may create the root: let it insert the first key.
      const octomap::OcTreeKey key = mortonToKey(codes[0]);
      NODE* leaf = tree_->updateNode(key, log_odds_update, true);
      if (colors) setColor(leaf, colors[0]);
      noteChange(codes[0]);
      ++codes;
      if (colors) ++colors;
      --n;
      codes_base_ = codes;
      colors_base_ = colors;
      if (n == 0) return;
    }
    descend(tree_->getRoot(), 0, false, codes, codes + n);
  }

  // Recomputes inner occupancy (and colour) on every path to the given leaves, bottom-up:
  // the same values as Tree::updateInnerOccupancy(), at the cost of the touched paths only.
  void updateInner(const std::uint64_t* codes, std::size_t n) {
    if (n == 0 || tree_->getRoot() == nullptr) return;
    inner(tree_->getRoot(), 0, codes, codes + n);
  }

 private:
  void setColor(NODE* leaf, const Rgb& c) {
    if constexpr (std::is_same_v<NODE, octomap::ColorOcTreeNode>) {
      if (leaf == nullptr) return;
      if (leaf->isColorSet()) {
        const octomap::ColorOcTreeNode::Color prev = leaf->getColor();
        leaf->setColor((prev.r + c[0]) / 2, (prev.g + c[1]) / 2, (prev.b + c[2]) / 2);
      } else {
        leaf->setColor(c[0], c[1], c[2]);
      }
    } else {
      (void)leaf;
      (void)c;
    }
  }

  void descend(NODE* node, unsigned depth, bool just_created, const std::uint64_t* begin,
               const std::uint64_t* end) {
    if (depth == kDepth) {
      if (changed_ == nullptr) {
        tree_->updateNodeLogOdds(node, update_);
        if (colors_base_) setColor(node, colors_base_[begin - codes_base_]);
        return;
      }
      const float value = node->getLogOdds();
      bool changed = just_created;
      if constexpr (std::is_same_v<NODE, octomap::ColorOcTreeNode>) {
        const octomap::ColorOcTreeNode::Color color = node->getColor();
        tree_->updateNodeLogOdds(node, update_);
        if (colors_base_) setColor(node, colors_base_[begin - codes_base_]);
        changed = changed || node->getColor() != color;
      } else {
        tree_->updateNodeLogOdds(node, update_);
      }
      if (changed || node->getLogOdds() != value) noteChange(*begin);
      return;
    }
    if (!tree_->nodeHasChildren(node) && !just_created) {
      // A pruned leaf: updateNode() would find it by search() and skip the update when clamped.
      const float value = node->getLogOdds();
      if ((update_ >= 0 && value >= tree_->getClampingThresMaxLog()) ||
          (update_ <= 0 && value <= tree_->getClampingThresMinLog())) {
        return;
      }
      tree_->expandNode(node);
    }
    const unsigned shift = 3 * (kDepth - 1 - depth);
    const std::uint64_t* it = begin;
    while (it != end) {
      const unsigned child = static_cast<unsigned>((*it >> shift) & 7);
      const std::uint64_t* run_end = it + 1;
      while (run_end != end && ((*run_end >> shift) & 7) == child) ++run_end;
      bool created = false;
      if (!tree_->nodeChildExists(node, child)) {
        tree_->createNodeChild(node, child);
        created = true;
      }
      descend(tree_->getNodeChild(node, child), depth + 1, created, it, run_end);
      it = run_end;
    }
  }

  void inner(NODE* node, unsigned depth, const std::uint64_t* begin, const std::uint64_t* end) {
    if (depth == kDepth || !tree_->nodeHasChildren(node)) return;
    const unsigned shift = 3 * (kDepth - 1 - depth);
    const std::uint64_t* it = begin;
    while (it != end) {
      const unsigned child = static_cast<unsigned>((*it >> shift) & 7);
      const std::uint64_t* run_end = it + 1;
      while (run_end != end && ((*run_end >> shift) & 7) == child) ++run_end;
      if (tree_->nodeChildExists(node, child)) {
        inner(tree_->getNodeChild(node, child), depth + 1, it, run_end);
      }
      it = run_end;
    }
    node->updateOccupancyChildren();
    if constexpr (std::is_same_v<NODE, octomap::ColorOcTreeNode>) node->updateColorChildren();
  }

  void noteChange(std::uint64_t code) {
    if (changed_ == nullptr) return;
    const std::uint64_t block = code >> changed_shift_;
    if (changed_->empty() || changed_->back() != block) changed_->push_back(block);
  }

  Tree* tree_;
  std::vector<std::uint64_t>* changed_ = nullptr;
  unsigned changed_shift_ = 0;
  float update_ = 0.0f;
  const std::uint64_t* codes_base_ = nullptr;
  const Rgb* colors_base_ = nullptr;
};

}  // namespace carve::mapping::internal
