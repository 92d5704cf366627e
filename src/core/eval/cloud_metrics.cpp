#include "carve_ros/core/eval/cloud_metrics.h"

#include <algorithm>
#include <cmath>
#include <unordered_map>

#include "carve_ros/core/common/error.h"
#include "carve_ros/core/geometry/umeyama.h"
#include "internal/kd_tree.h"

namespace carve::eval {
namespace {

std::vector<Eigen::Vector3f> finitePoints(const PointCloud& cloud) {
  std::vector<Eigen::Vector3f> out;
  out.reserve(cloud.points.size());
  for (const auto& p : cloud.points) {
    if (p.allFinite()) out.push_back(p);
  }
  return out;
}

// Distances from each point of `from` to its nearest in the tree.
std::vector<float> nearestDistances(const std::vector<Eigen::Vector3f>& from,
                                    const internal::KdTree& to) {
  std::vector<float> d(from.size());
  for (std::size_t i = 0; i < from.size(); ++i) d[i] = std::sqrt(to.nearest(from[i]).second);
  return d;
}

Eigen::Vector3f transform(const geometry::Sim3& S, const Eigen::Vector3f& p) {
  return S.apply(p.cast<double>()).cast<float>();
}

// Trimmed Sim(3) ICP of `pred` onto `gt` from a start that matches the centroids and RMS
// spreads of the raw clouds (same sampling on both sides, unlike voxel-downsampled ones).
geometry::Sim3 icpSim3(const std::vector<Eigen::Vector3f>& gt,
                       const std::vector<Eigen::Vector3f>& pred,
                       const std::vector<Eigen::Vector3f>& gt_raw,
                       const std::vector<Eigen::Vector3f>& pred_raw,
                       const CloudEvalConfig& config) {
  auto centroidSpread = [](const std::vector<Eigen::Vector3f>& pts) {
    Eigen::Vector3d c = Eigen::Vector3d::Zero();
    for (const auto& p : pts) c += p.cast<double>();
    c /= static_cast<double>(pts.size());
    double s = 0.0;
    for (const auto& p : pts) s += (p.cast<double>() - c).squaredNorm();
    return std::make_pair(c, std::sqrt(s / pts.size()));
  };
  const auto [c_gt, s_gt] = centroidSpread(gt_raw);
  const auto [c_pred, s_pred] = centroidSpread(pred_raw);
  geometry::Sim3 S;
  S.scale = s_pred > 0.0 ? s_gt / s_pred : 1.0;
  S.t = c_gt - S.scale * c_pred;
  const internal::KdTree tree(gt);
  for (int iteration = 0; iteration < config.icp_iterations; ++iteration) {
    std::vector<std::pair<float, std::pair<int, int>>> matches(pred.size());
    for (std::size_t i = 0; i < pred.size(); ++i) {
      const auto [j, d2] = tree.nearest(transform(S, pred[i]));
      matches[i] = {d2, {static_cast<int>(i), j}};
    }
    const std::size_t keep = std::max<std::size_t>(
        3, static_cast<std::size_t>(config.icp_keep_fraction * matches.size()));
    if (keep < matches.size()) {
      std::nth_element(matches.begin(), matches.begin() + keep, matches.end());
      matches.resize(keep);
    }
    Eigen::Matrix3Xd src(3, matches.size()), dst(3, matches.size());
    for (std::size_t k = 0; k < matches.size(); ++k) {
      src.col(k) = pred[matches[k].second.first].cast<double>();
      dst.col(k) = gt[matches[k].second.second].cast<double>();
    }
    // Umeyama's scale shrinks on nearest-neighbour pairs (each pred point snaps to a gt point
    // nearer the centre of the overlap), and iterating compounds it; Horn's symmetric scale,
    // the ratio of the pairs' spreads, does not. The rotation then follows at that scale.
    const Eigen::Vector3d mu_src = src.rowwise().mean();
    const Eigen::Vector3d mu_dst = dst.rowwise().mean();
    const double var_src = (src.colwise() - mu_src).squaredNorm();
    const double var_dst = (dst.colwise() - mu_dst).squaredNorm();
    if (!(var_src > 0.0)) break;
    const auto next =
        geometry::umeyama(src, dst, Eigen::VectorXd::Ones(src.cols()),
                          geometry::UmeyamaMode::kFixedScale, std::sqrt(var_dst / var_src));
    if (!next) break;
    const bool converged = (next->t - S.t).norm() < 1e-7 * std::max(1.0, s_gt) &&
                           std::abs(next->scale - S.scale) < 1e-9;
    S = *next;
    if (converged) break;
  }
  return S;
}

}  // namespace

std::string CloudEvalConfig::validate() const {
  if (!(voxel_m >= 0.0)) return "voxel must be >= 0 m";
  if (icp_iterations < 0) return "icp_iterations must be >= 0";
  if (!(icp_keep_fraction > 0.0 && icp_keep_fraction <= 1.0)) {
    return "icp_keep_fraction must be in (0, 1]";
  }
  return {};
}

CloudEvalConfig::Alignment parseCloudAlignment(const std::string& name) {
  if (name == "sim3") return CloudEvalConfig::Alignment::kSim3;
  if (name == "none") return CloudEvalConfig::Alignment::kNone;
  throw Error("unknown cloud alignment '" + name + "' (valid: sim3, none)");
}

PointCloud voxelDownsample(const PointCloud& cloud, double voxel_m) {
  if (!(voxel_m > 0.0)) {
    PointCloud out;
    out.points = finitePoints(cloud);
    return out;
  }
  struct Cell {
    Eigen::Vector3d sum = Eigen::Vector3d::Zero();
    int count = 0;
  };
  auto key = [](std::int64_t x, std::int64_t y, std::int64_t z) {
    // 21 bits per axis: +-1M voxels (20 km at 2 cm) per axis.
    constexpr std::int64_t kMask = (1 << 21) - 1;
    return ((x & kMask) << 42) | ((y & kMask) << 21) | (z & kMask);
  };
  std::unordered_map<std::int64_t, Cell> cells;
  std::vector<std::int64_t> order;  // first-seen order, for a deterministic output
  for (const auto& p : cloud.points) {
    if (!p.allFinite()) continue;
    const auto k = key(static_cast<std::int64_t>(std::floor(p.x() / voxel_m)),
                       static_cast<std::int64_t>(std::floor(p.y() / voxel_m)),
                       static_cast<std::int64_t>(std::floor(p.z() / voxel_m)));
    auto [it, inserted] = cells.try_emplace(k);
    if (inserted) order.push_back(k);
    it->second.sum += p.cast<double>();
    ++it->second.count;
  }
  PointCloud out;
  out.points.reserve(order.size());
  for (const auto k : order) {
    const Cell& c = cells[k];
    out.points.push_back((c.sum / c.count).cast<float>());
  }
  return out;
}

double fscore(const std::vector<float>& pred_to_gt_m, const std::vector<float>& gt_to_pred_m,
              double tau_m) {
  auto share = [tau_m](const std::vector<float>& d) {
    if (d.empty()) return 0.0;
    return static_cast<double>(
               std::count_if(d.begin(), d.end(), [tau_m](float x) { return x < tau_m; })) /
           d.size();
  };
  const double precision = share(pred_to_gt_m);
  const double recall = share(gt_to_pred_m);
  return precision + recall > 0.0 ? 2.0 * precision * recall / (precision + recall) : 0.0;
}

CloudResult evaluateClouds(const PointCloud& gt, const PointCloud& pred,
                           const CloudEvalConfig& config) {
  if (const auto error = config.validate(); !error.empty()) {
    throw Error("cloud evaluation: " + error);
  }
  CloudResult result;
  result.alignment_method = "none";
  PointCloud aligned = pred;
  if (config.alignment == CloudEvalConfig::Alignment::kSim3) {
    if (gt.points.size() == pred.points.size() && !gt.points.empty()) {
      std::vector<int> both;
      for (std::size_t i = 0; i < gt.points.size(); ++i) {
        if (gt.points[i].allFinite() && pred.points[i].allFinite()) both.push_back(i);
      }
      Eigen::Matrix3Xd src(3, both.size()), dst(3, both.size());
      for (std::size_t k = 0; k < both.size(); ++k) {
        src.col(k) = pred.points[both[k]].cast<double>();
        dst.col(k) = gt.points[both[k]].cast<double>();
      }
      const auto S = geometry::umeyama(src, dst, geometry::UmeyamaMode::kSim3);
      if (!S) throw Error("cloud evaluation: Sim(3) alignment is degenerate");
      result.S_gt_pred = *S;
      result.alignment_method = "correspondences";
    } else {
      const auto gt_small = finitePoints(voxelDownsample(gt, std::max(config.voxel_m, 0.02)));
      const auto pred_small = finitePoints(pred);
      if (gt_small.size() < 3 || pred_small.size() < 3) {
        throw Error("cloud evaluation: fewer than 3 points to align");
      }
      // ICP runs on a few thousand points at most: plenty for 7 parameters.
      std::vector<Eigen::Vector3f> pred_sample;
      const std::size_t step = std::max<std::size_t>(1, pred_small.size() / 20000);
      for (std::size_t i = 0; i < pred_small.size(); i += step)
        pred_sample.push_back(pred_small[i]);
      result.S_gt_pred = icpSim3(gt_small, pred_sample, finitePoints(gt), pred_small, config);
      result.alignment_method = "icp";
    }
    for (auto& p : aligned.points) p = transform(result.S_gt_pred, p);
  }
  const auto gt_points = finitePoints(voxelDownsample(gt, config.voxel_m));
  const auto pred_points = finitePoints(voxelDownsample(aligned, config.voxel_m));
  if (gt_points.empty()) throw Error("cloud evaluation: the ground-truth cloud has no points");
  if (pred_points.empty()) throw Error("cloud evaluation: the predicted cloud has no points");
  const internal::KdTree gt_tree(gt_points);
  const internal::KdTree pred_tree(pred_points);
  const auto pred_to_gt = nearestDistances(pred_points, gt_tree);
  const auto gt_to_pred = nearestDistances(gt_points, pred_tree);
  auto mean = [](const std::vector<float>& d) {
    double s = 0.0;
    for (float x : d) s += x;
    return s / d.size();
  };
  result.accuracy = mean(pred_to_gt);
  result.completion = mean(gt_to_pred);
  result.chamfer_l1 = 0.5 * (result.accuracy + result.completion);
  result.fscore_5cm = fscore(pred_to_gt, gt_to_pred, 0.05);
  result.fscore_25cm = fscore(pred_to_gt, gt_to_pred, 0.25);
  result.fscore_50cm = fscore(pred_to_gt, gt_to_pred, 0.50);
  result.points_gt = gt_points.size();
  result.points_pred = pred_points.size();
  return result;
}

}  // namespace carve::eval
