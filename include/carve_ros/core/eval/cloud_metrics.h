#pragma once

#include <string>
#include <vector>

#include "carve_ros/core/common/point_cloud.h"
#include "carve_ros/core/geometry/sim3.h"

namespace carve::eval {

// The paper's point-cloud protocol (DESIGN.md §5): Sim(3)-align the prediction to the ground
// truth, voxel-downsample both, then accuracy (pred -> gt), completion (gt -> pred),
// Chamfer-L1 = their mean, and F-score at 5/25/50 cm.
struct CloudEvalConfig {
  enum class Alignment {
    kSim3,  // Umeyama on index correspondences when both clouds have the same number of points
            // (the same frames and pixel grid), else Sim(3) ICP from a centroid/spread start
    kNone,
  };
  Alignment alignment = Alignment::kSim3;
  double voxel_m = 0.02;  // 0: no downsampling
  int icp_iterations = 40;
  double icp_keep_fraction = 0.9;  // closest pairs kept per ICP iteration (trimmed ICP)
  std::string validate() const;
};
CloudEvalConfig::Alignment parseCloudAlignment(const std::string& name);  // "sim3|none"

struct CloudResult {
  double accuracy = 0.0;    // mean distance pred -> nearest gt, metres
  double completion = 0.0;  // mean distance gt -> nearest pred
  double chamfer_l1 = 0.0;  // (accuracy + completion) / 2
  double fscore_5cm = 0.0;
  double fscore_25cm = 0.0;
  double fscore_50cm = 0.0;
  std::size_t points_gt = 0;  // after downsampling
  std::size_t points_pred = 0;
  std::string alignment_method;  // "correspondences", "icp" or "none"
  geometry::Sim3 S_gt_pred;
};

// Voxel-grid downsampling: one point per occupied voxel, the centroid (colour dropped).
PointCloud voxelDownsample(const PointCloud& cloud, double voxel_m);

// F-score at threshold tau: 2PR/(P+R), P = share of pred within tau of gt, R = the converse.
double fscore(const std::vector<float>& pred_to_gt_m, const std::vector<float>& gt_to_pred_m,
              double tau_m);

// Throws carve::Error when a cloud is empty (after dropping non-finite points).
CloudResult evaluateClouds(const PointCloud& gt, const PointCloud& pred,
                           const CloudEvalConfig& config = {});

}  // namespace carve::eval
