#pragma once

#include <algorithm>
#include <limits>
#include <vector>

#include <Eigen/Core>

namespace carve::eval::internal {

// A static 3-D kd-tree for nearest-neighbour queries (median splits on the widest axis,
// small leaves). Enough for evaluation-sized clouds without an extra dependency.
class KdTree {
 public:
  explicit KdTree(const std::vector<Eigen::Vector3f>& points) : points_(points) {
    order_.resize(points_.size());
    for (std::size_t i = 0; i < order_.size(); ++i) order_[i] = static_cast<int>(i);
    if (!order_.empty()) build(0, static_cast<int>(order_.size()));
  }

  bool empty() const { return points_.empty(); }

  // Index of the nearest point and its squared distance (-1 when the tree is empty).
  std::pair<int, float> nearest(const Eigen::Vector3f& q) const {
    int best = -1;
    float best_d2 = std::numeric_limits<float>::infinity();
    if (!nodes_.empty()) search(0, q, best, best_d2);
    return {best, best_d2};
  }

 private:
  struct Node {
    int begin, end;  // range in order_
    int axis = -1;   // -1: leaf
    float split = 0.0f;
    int left = -1, right = -1;
  };
  static constexpr int kLeafSize = 12;

  int build(int begin, int end) {
    const int id = static_cast<int>(nodes_.size());
    nodes_.push_back(Node{begin, end});
    if (end - begin <= kLeafSize) return id;
    Eigen::Vector3f lo = points_[order_[begin]], hi = lo;
    for (int i = begin; i < end; ++i) {
      lo = lo.cwiseMin(points_[order_[i]]);
      hi = hi.cwiseMax(points_[order_[i]]);
    }
    int axis;
    (hi - lo).maxCoeff(&axis);
    const int mid = (begin + end) / 2;
    std::nth_element(order_.begin() + begin, order_.begin() + mid, order_.begin() + end,
                     [&](int a, int b) { return points_[a][axis] < points_[b][axis]; });
    const float split = points_[order_[mid]][axis];
    const int left = build(begin, mid);
    const int right = build(mid, end);
    nodes_[id].axis = axis;
    nodes_[id].split = split;
    nodes_[id].left = left;
    nodes_[id].right = right;
    return id;
  }

  void search(int id, const Eigen::Vector3f& q, int& best, float& best_d2) const {
    const Node& node = nodes_[id];
    if (node.axis < 0) {
      for (int i = node.begin; i < node.end; ++i) {
        const float d2 = (points_[order_[i]] - q).squaredNorm();
        if (d2 < best_d2) {
          best_d2 = d2;
          best = order_[i];
        }
      }
      return;
    }
    const float diff = q[node.axis] - node.split;
    const int near = diff < 0.0f ? node.left : node.right;
    const int far = diff < 0.0f ? node.right : node.left;
    search(near, q, best, best_d2);
    if (diff * diff < best_d2) search(far, q, best, best_d2);
  }

  const std::vector<Eigen::Vector3f>& points_;
  std::vector<int> order_;
  std::vector<Node> nodes_;
};

}  // namespace carve::eval::internal
