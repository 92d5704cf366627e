#pragma once

#include <octomap/ColorOcTree.h>
#include <octomap/OcTree.h>

#include "carve_ros/core/common/error.h"

namespace carve::mapping::internal {

// Calls fn(tree) with the concrete tree type (octomap::OcTree or octomap::ColorOcTree), so the
// templated leaf iterators can be used on an AbstractOccupancyOcTree.
template <typename Tree, typename Fn>
decltype(auto) visitTree(Tree& tree, Fn&& fn) {
  using Plain = std::conditional_t<std::is_const_v<Tree>, const octomap::OcTree, octomap::OcTree>;
  using Color =
      std::conditional_t<std::is_const_v<Tree>, const octomap::ColorOcTree, octomap::ColorOcTree>;
  if (auto* color = dynamic_cast<Color*>(&tree)) return fn(*color);
  if (auto* plain = dynamic_cast<Plain*>(&tree)) return fn(*plain);
  throw Error("octomap tree type '" + tree.getTreeType() +
              "' is not supported, expected OcTree or ColorOcTree");
}

}  // namespace carve::mapping::internal
