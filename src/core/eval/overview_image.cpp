#include "carve_ros/core/eval/overview_image.h"

#include <algorithm>
#include <cmath>

#include <opencv2/imgproc.hpp>

#include "carve_ros/core/geometry/gravity.h"

namespace carve::eval {
namespace {

const cv::Scalar kEstimated(0, 140, 255);    // orange (BGR)
const cv::Scalar kGroundTruth(60, 200, 60);  // green
const cv::Scalar kLoop(200, 40, 200);        // magenta: loop closures
const cv::Scalar kText(30, 30, 30);
constexpr int kMapSize = 620;
constexpr int kStripHeight = 150;

// Orthonormal basis (right, forward, up), up estimated from the cameras' axes.
Eigen::Matrix3d topDownBasis(const std::vector<Eigen::Isometry3d>& poses) {
  const Eigen::Vector3d up = geometry::estimateUpFromCameras(poses);
  Eigen::Vector3d seed =
      std::abs(up.x()) < 0.9 ? Eigen::Vector3d::UnitX() : Eigen::Vector3d::UnitY();
  const Eigen::Vector3d right = (seed - seed.dot(up) * up).normalized();
  const Eigen::Vector3d forward = up.cross(right);
  Eigen::Matrix3d basis;
  basis.row(0) = right;
  basis.row(1) = forward;
  basis.row(2) = up;
  return basis;
}

double percentile(std::vector<double> values, double q) {
  if (values.empty()) return 0.0;
  const std::size_t k = std::min(values.size() - 1, static_cast<std::size_t>(q * values.size()));
  std::nth_element(values.begin(), values.begin() + k, values.end());
  return values[k];
}

cv::Mat colorize(const cv::Mat& values, int colormap) {
  cv::Mat finite = values.clone();
  cv::Mat valid = finite == finite;  // false for NaN
  double lo = 0, hi = 1;
  if (cv::countNonZero(valid) > 0) cv::minMaxLoc(finite, &lo, &hi, nullptr, nullptr, valid);
  cv::Mat scaled;
  finite.setTo(lo, ~valid);
  finite.convertTo(scaled, CV_8U, 255.0 / std::max(1e-9, hi - lo),
                   -lo * 255.0 / std::max(1e-9, hi - lo));
  cv::Mat colored;
  cv::applyColorMap(scaled, colored, colormap);
  colored.setTo(cv::Scalar(0, 0, 0), ~valid);
  return colored;
}

cv::Mat fitHeight(const cv::Mat& image, int height) {
  cv::Mat out;
  const int width = std::max(1, image.cols * height / std::max(1, image.rows));
  cv::resize(image, out, cv::Size(width, height), 0, 0, cv::INTER_AREA);
  return out;
}

cv::Mat renderTopDown(const OverviewInput& input) {
  cv::Mat map(kMapSize, kMapSize, CV_8UC3, cv::Scalar(255, 255, 255));
  std::vector<Eigen::Isometry3d> poses = input.estimated_T_W_C;
  poses.insert(poses.end(), input.ground_truth_T_W_C.begin(), input.ground_truth_T_W_C.end());
  if (poses.empty() && input.points_W.empty()) return map;
  const Eigen::Matrix3d basis = topDownBasis(poses);

  std::vector<Eigen::Vector3d> projected;
  projected.reserve(input.points_W.size());
  std::vector<double> heights;
  for (const auto& p : input.points_W) {
    if (!p.allFinite()) continue;
    projected.push_back(basis * p.cast<double>());
    heights.push_back(projected.back().z());
  }
  // Extent: the central 98% of points plus every camera.
  std::vector<double> xs, ys;
  for (const auto& q : projected) {
    xs.push_back(q.x());
    ys.push_back(q.y());
  }
  double x0 = percentile(xs, 0.01), x1 = percentile(xs, 0.99);
  double y0 = percentile(ys, 0.01), y1 = percentile(ys, 0.99);
  if (projected.empty()) x0 = y0 = 1e9, x1 = y1 = -1e9;
  for (const auto& T : poses) {
    const Eigen::Vector3d c = basis * T.translation();
    x0 = std::min(x0, c.x()), x1 = std::max(x1, c.x());
    y0 = std::min(y0, c.y()), y1 = std::max(y1, c.y());
  }
  const double span = std::max({x1 - x0, y1 - y0, 1e-6}) * 1.08;
  const double cx = 0.5 * (x0 + x1), cy = 0.5 * (y0 + y1);
  const double px_per_unit = kMapSize / span;
  auto toPixel = [&](const Eigen::Vector3d& q) {
    return cv::Point(static_cast<int>((q.x() - cx) * px_per_unit + kMapSize / 2),
                     static_cast<int>(kMapSize / 2 - (q.y() - cy) * px_per_unit));
  };

  // Occupancy by height band: near the floor = free, between floor and ceiling = obstacle.
  const double floor = percentile(heights, 0.03), ceiling = percentile(heights, 0.97);
  const double band = 0.12 * std::max(1e-6, ceiling - floor);
  cv::Mat obstacle(kMapSize, kMapSize, CV_32S, cv::Scalar(0));
  cv::Mat free(kMapSize, kMapSize, CV_32S, cv::Scalar(0));
  for (const auto& q : projected) {
    const cv::Point p = toPixel(q);
    if (p.x < 0 || p.y < 0 || p.x >= kMapSize || p.y >= kMapSize) continue;
    if (q.z() < floor + band) {
      ++free.at<int>(p);
    } else if (q.z() < ceiling - band) {
      ++obstacle.at<int>(p);
    }
  }
  for (int v = 0; v < kMapSize; ++v) {
    for (int u = 0; u < kMapSize; ++u) {
      if (obstacle.at<int>(v, u) > 0) {
        const int shade = std::max(0, 90 - 8 * obstacle.at<int>(v, u));
        map.at<cv::Vec3b>(v, u) = cv::Vec3b(shade, shade, shade);
      } else if (free.at<int>(v, u) > 0) {
        map.at<cv::Vec3b>(v, u) = cv::Vec3b(215, 215, 215);
      }
    }
  }
  auto drawPath = [&](const std::vector<Eigen::Isometry3d>& path, const cv::Scalar& color) {
    for (std::size_t i = 1; i < path.size(); ++i) {
      cv::line(map, toPixel(basis * path[i - 1].translation()),
               toPixel(basis * path[i].translation()), color, 2, cv::LINE_AA);
    }
    if (!path.empty())
      cv::circle(map, toPixel(basis * path.front().translation()), 5, color, -1, cv::LINE_AA);
  };
  drawPath(input.ground_truth_T_W_C, kGroundTruth);
  drawPath(input.estimated_T_W_C, kEstimated);
  for (const auto& [a, b] : input.loop_edges) {
    if (a >= input.estimated_T_W_C.size() || b >= input.estimated_T_W_C.size()) continue;
    const cv::Point pa = toPixel(basis * input.estimated_T_W_C[a].translation());
    const cv::Point pb = toPixel(basis * input.estimated_T_W_C[b].translation());
    cv::line(map, pa, pb, kLoop, 2, cv::LINE_AA);
    cv::circle(map, pa, 4, kLoop, -1, cv::LINE_AA);
    cv::circle(map, pb, 4, kLoop, -1, cv::LINE_AA);
  }
  cv::rectangle(map, cv::Rect(0, 0, kMapSize, kMapSize), cv::Scalar(120, 120, 120), 1);
  return map;
}

}  // namespace

cv::Mat renderOverview(const OverviewInput& input) {
  const cv::Mat top = renderTopDown(input);

  // Strip: one column per frame, rows input / depth / confidence.
  std::vector<cv::Mat> columns;
  for (const auto& frame : input.frames) {
    std::vector<cv::Mat> cells;
    if (!frame.rgb.empty()) {
      cv::Mat bgr;
      cv::cvtColor(frame.rgb, bgr, cv::COLOR_RGB2BGR);
      cells.push_back(fitHeight(bgr, kStripHeight));
    }
    if (!frame.depth.empty())
      cells.push_back(fitHeight(colorize(frame.depth, cv::COLORMAP_TURBO), kStripHeight));
    if (!frame.confidence.empty())
      cells.push_back(fitHeight(colorize(frame.confidence, cv::COLORMAP_VIRIDIS), kStripHeight));
    if (cells.empty()) continue;
    const int width = cells.front().cols;
    for (auto& cell : cells) cv::resize(cell, cell, cv::Size(width, kStripHeight));
    cv::Mat column;
    cv::vconcat(cells, column);
    cv::putText(column, frame.label, cv::Point(6, 18), cv::FONT_HERSHEY_SIMPLEX, 0.5,
                cv::Scalar(255, 255, 255), 1, cv::LINE_AA);
    columns.push_back(column);
  }
  cv::Mat strip;
  if (!columns.empty()) {
    const int height = columns.front().rows;
    for (auto& c : columns) {
      if (c.rows != height) cv::resize(c, c, cv::Size(c.cols * height / c.rows, height));
      cv::copyMakeBorder(c, c, 0, 0, 0, 4, cv::BORDER_CONSTANT, cv::Scalar(255, 255, 255));
    }
    cv::hconcat(columns, strip);
  }

  const int header = 40 + 20 * static_cast<int>(input.lines.size()) + 30;
  const int width = std::max(kMapSize + 20, strip.cols + 20);
  const int height = header + kMapSize + 20 + (strip.empty() ? 0 : strip.rows + 30);
  cv::Mat canvas(height, width, CV_8UC3, cv::Scalar(255, 255, 255));
  cv::putText(canvas, input.title, cv::Point(10, 28), cv::FONT_HERSHEY_SIMPLEX, 0.7, kText, 2,
              cv::LINE_AA);
  int y = 52;
  for (const auto& line : input.lines) {
    cv::putText(canvas, line, cv::Point(10, y), cv::FONT_HERSHEY_SIMPLEX, 0.5, kText, 1,
                cv::LINE_AA);
    y += 20;
  }
  // Legend.
  cv::line(canvas, cv::Point(12, y + 2), cv::Point(40, y + 2), kEstimated, 3);
  cv::putText(canvas, "estimated", cv::Point(46, y + 7), cv::FONT_HERSHEY_SIMPLEX, 0.5, kText, 1,
              cv::LINE_AA);
  cv::line(canvas, cv::Point(140, y + 2), cv::Point(168, y + 2), kGroundTruth, 3);
  cv::putText(canvas, "ground truth", cv::Point(174, y + 7), cv::FONT_HERSHEY_SIMPLEX, 0.5, kText,
              1, cv::LINE_AA);
  cv::line(canvas, cv::Point(290, y + 2), cv::Point(318, y + 2), kLoop, 3);
  cv::putText(canvas, "loop", cv::Point(324, y + 7), cv::FONT_HERSHEY_SIMPLEX, 0.5, kText, 1,
              cv::LINE_AA);
  cv::putText(canvas, "top-down: walls dark, floor light", cv::Point(380, y + 7),
              cv::FONT_HERSHEY_SIMPLEX, 0.5, kText, 1, cv::LINE_AA);
  top.copyTo(canvas(cv::Rect(10, header, kMapSize, kMapSize)));
  if (!strip.empty()) {
    const int sy = header + kMapSize + 20;
    cv::putText(canvas, "input / depth / confidence", cv::Point(10, sy + 14),
                cv::FONT_HERSHEY_SIMPLEX, 0.5, kText, 1, cv::LINE_AA);
    strip.copyTo(canvas(cv::Rect(10, sy + 24, std::min(strip.cols, width - 10), strip.rows)));
  }
  return canvas;
}

}  // namespace carve::eval
