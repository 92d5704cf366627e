#pragma once

#include <string>
#include <utility>
#include <vector>

#include <Eigen/Geometry>
#include <opencv2/core.hpp>

namespace carve::eval {

// A few frames shown as input / depth / confidence in the overview's strip.
struct OverviewFrame {
  cv::Mat rgb;         // CV_8UC3 RGB
  cv::Mat depth;       // CV_32FC1, NaN invalid
  cv::Mat confidence;  // CV_32FC1 (may be empty)
  std::string label;
};

// Everything the overview picture shows; points and poses in one frame (the ground truth's,
// after alignment, when there is one).
struct OverviewInput {
  std::string title;
  std::vector<std::string> lines;  // summary lines printed under the title
  std::vector<Eigen::Vector3f> points_W;
  std::vector<Eigen::Isometry3d> estimated_T_W_C;
  std::vector<Eigen::Isometry3d> ground_truth_T_W_C;  // may be empty
  // Loop closures: pairs of indices into estimated_T_W_C, drawn as edges between the two poses.
  std::vector<std::pair<std::size_t, std::size_t>> loop_edges;
  std::vector<OverviewFrame> frames;
};

// A picture read at a glance: a top-down occupancy view (walls dark, floor light, seen from
// "up" = the mean of the cameras' up axes, so it needs no gravity) with the estimated (orange)
// and ground-truth (green) trajectories, loop edges (magenta), and a strip of input / depth /
// confidence. BGR.
cv::Mat renderOverview(const OverviewInput& input);

}  // namespace carve::eval
