#include "carve_ros/core/stream/metric_scale.h"

#include <cmath>
#include <optional>
#include <sstream>

#include <Eigen/Eigenvalues>

#include "carve_ros/core/common/enum_names.h"
#include "carve_ros/core/common/error.h"
#include "carve_ros/core/common/log.h"
#include "carve_ros/core/geometry/umeyama.h"
#include "carve_ros/core/geometry/unprojection.h"
#include "carve_ros/core/geometry/weighted_median.h"

namespace carve::stream {

namespace {

// Sim(3) from chain centres to external centres: Umeyama, or for collinear chain centres (a
// straight path, where Umeyama's rotation about the line is undetermined) the least-squares
// scale along the line with the smallest rotation mapping the chain's line onto the external
// one. Empty when the chain centres do not spread at all.
std::optional<geometry::Sim3> fitCentres(const Eigen::Matrix3Xd& src, const Eigen::Matrix3Xd& dst) {
  if (auto S = geometry::umeyama(src, dst)) return S;
  const Eigen::Vector3d mu_src = src.rowwise().mean();
  const Eigen::Vector3d mu_dst = dst.rowwise().mean();
  const Eigen::Matrix3Xd a = src.colwise() - mu_src;
  const Eigen::Matrix3Xd b = dst.colwise() - mu_dst;
  const auto principal = [](const Eigen::Matrix3Xd& m) {
    Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig(m * m.transpose());
    return Eigen::Vector3d(eig.eigenvectors().col(2));  // largest eigenvalue last
  };
  const Eigen::Vector3d dir_src = principal(a);
  Eigen::Vector3d dir_dst = principal(b);
  const Eigen::VectorXd along_src = a.transpose() * dir_src;
  const Eigen::VectorXd along_dst = b.transpose() * dir_dst;
  const double var = along_src.squaredNorm();
  if (!(var > 1e-300)) return std::nullopt;
  double scale = along_src.dot(along_dst) / var;
  if (scale < 0.0) {
    scale = -scale;
    dir_dst = -dir_dst;
  }
  if (!(scale > 0.0) || !std::isfinite(scale)) return std::nullopt;
  geometry::Sim3 S;
  S.scale = scale;
  S.R = Eigen::Quaterniond::FromTwoVectors(dir_src, dir_dst).toRotationMatrix();
  S.t = mu_dst - scale * (S.R * mu_src);
  return S;
}

}  // namespace

const std::vector<std::pair<std::string, ScaleMode>>& scaleModeNames() {
  static const std::vector<std::pair<std::string, ScaleMode>> kNames = {
      {"none", ScaleMode::kNone},
      {"fixed", ScaleMode::kFixed},
      {"metric_depth", ScaleMode::kMetricDepth},
      {"external_trajectory", ScaleMode::kExternalTrajectory}};
  return kNames;
}

ScaleMode scaleModeFromName(const std::string& name) {
  return enumFromName(scaleModeNames(), name, "scale mode");
}

std::string scaleModeName(ScaleMode mode) { return enumName(scaleModeNames(), mode); }

std::string MetricScaleConfig::validate() const {
  std::ostringstream why;
  if (!(fixed_scale > 0.0) || !std::isfinite(fixed_scale)) {
    why << "fixed_scale must be > 0, got " << fixed_scale << "; ";
  }
  if (min_depth_pixels < 1)
    why << "min_depth_pixels must be >= 1, got " << min_depth_pixels << "; ";
  if (pixel_stride < 1) why << "pixel_stride must be >= 1, got " << pixel_stride << "; ";
  if (min_trajectory_poses < 3) {
    why << "min_trajectory_poses must be >= 3, got " << min_trajectory_poses << "; ";
  }
  if (!(min_baseline_m >= 0.0))
    why << "min_baseline_m must be >= 0, got " << min_baseline_m << "; ";
  if (max_samples < 3) why << "max_samples must be >= 3, got " << max_samples << "; ";
  return why.str();
}

MetricScaleEstimator::MetricScaleEstimator(const Config& config) : config_(config) {
  if (const std::string err = config_.validate(); !err.empty()) {
    throw Error("MetricScaleConfig: " + err);
  }
}

void MetricScaleEstimator::reset() {
  frame_ratios_.clear();
  centres_.clear();
  missing_ = 0;
  unusable_ = 0;
}

void MetricScaleEstimator::observeDepth(const cv::Mat& depth_chain, double to_chain,
                                        const engine::PreprocessInfo& pre, const Frame& frame) {
  if (config_.mode != ScaleMode::kMetricDepth) return;
  const cv::Mat& metric = frame.ground_truth.depth_m;
  if (depth_chain.empty()) return;
  if (metric.empty()) {
    ++missing_;
    return;
  }
  if (metric.type() != CV_32FC1 && metric.type() != CV_16UC1) {
    ++unusable_;
    CARVE_LOG(kWarn) << "metric depth of frame " << frame.name << ": expected CV_32FC1 metres or "
                     << "CV_16UC1 millimetres, got type " << metric.type() << "; ignored";
    return;
  }
  // Network pixel -> source pixel -> metric depth pixel (proportional resolution).
  const int orig_w = pre.original_width > 0 ? pre.original_width : depth_chain.cols;
  const int orig_h = pre.original_height > 0 ? pre.original_height : depth_chain.rows;
  const double sx = pre.resized_width > 0 ? static_cast<double>(pre.resized_width) / orig_w : 1.0;
  const double sy = pre.resized_height > 0 ? static_cast<double>(pre.resized_height) / orig_h : 1.0;
  const double mx = static_cast<double>(metric.cols) / orig_w;
  const double my = static_cast<double>(metric.rows) / orig_h;
  std::vector<double> ratios;
  const bool millimetres = metric.type() == CV_16UC1;
  for (int v = 0; v < depth_chain.rows; v += config_.pixel_stride) {
    const float* d = depth_chain.ptr<float>(v);
    // Pixel centres: network (u + 0.5) -> resized (+ offset) -> source (/ s) -> metric (* m);
    // the metric pixel is the one that contains that point.
    const double y_m = std::floor((v + 0.5 + pre.offset_y) / sy * my);
    if (!(y_m >= 0.0 && y_m < metric.rows)) continue;
    const int y = static_cast<int>(y_m);
    for (int u = 0; u < depth_chain.cols; u += config_.pixel_stride) {
      if (!geometry::validDepth(d[u])) continue;
      const double x_m = std::floor((u + 0.5 + pre.offset_x) / sx * mx);
      if (!(x_m >= 0.0 && x_m < metric.cols)) continue;
      const int x = static_cast<int>(x_m);
      double m = 0.0;
      if (millimetres) {
        const std::uint16_t mm = metric.at<std::uint16_t>(y, x);
        if (mm == 0 || mm == 65535) continue;  // invalid / saturated
        m = mm * 1e-3;
      } else {
        m = metric.at<float>(y, x);
        if (!(m > 0.0) || !std::isfinite(m)) continue;
      }
      ratios.push_back(m / (d[u] * to_chain));
    }
  }
  if (static_cast<int>(ratios.size()) < config_.min_depth_pixels) {
    ++unusable_;
    return;
  }
  frame_ratios_.push_back(geometry::median(std::move(ratios)));
  while (frame_ratios_.size() > config_.max_samples) frame_ratios_.pop_front();
}

void MetricScaleEstimator::observePose(const Eigen::Isometry3d& T_W_C, const Frame& frame) {
  if (config_.mode != ScaleMode::kExternalTrajectory) return;
  if (!frame.ground_truth.T_W_C) {
    ++missing_;
    return;
  }
  observeExternalPose(T_W_C, *frame.ground_truth.T_W_C);
}

void MetricScaleEstimator::observeExternalPose(const Eigen::Isometry3d& T_W_C,
                                               const Eigen::Isometry3d& T_E_C) {
  if (!T_W_C.translation().allFinite() || !T_E_C.translation().allFinite()) {
    ++unusable_;
    return;
  }
  centres_.emplace_back(T_W_C.translation(), T_E_C.translation());
  while (centres_.size() > config_.max_samples) centres_.pop_front();
}

ScaleEstimate MetricScaleEstimator::estimate() const {
  ScaleEstimate e;
  e.mode = config_.mode;
  e.missing_references = missing_;
  e.unusable_references = unusable_;
  switch (config_.mode) {
    case ScaleMode::kNone:
      break;
    case ScaleMode::kFixed:
      e.scale = config_.fixed_scale;
      e.metric = true;
      break;
    case ScaleMode::kMetricDepth:
      if (!frame_ratios_.empty()) {
        e.scale = geometry::median(std::vector<double>(frame_ratios_.begin(), frame_ratios_.end()));
        e.metric = true;
        e.samples = static_cast<int>(frame_ratios_.size());
      }
      break;
    case ScaleMode::kExternalTrajectory: {
      const int n = static_cast<int>(centres_.size());
      if (n < config_.min_trajectory_poses) break;
      Eigen::Matrix3Xd src(3, n), dst(3, n);
      for (int i = 0; i < n; ++i) {
        src.col(i) = centres_[i].first;
        dst.col(i) = centres_[i].second;
      }
      const Eigen::Vector3d mu = dst.rowwise().mean();
      const double spread = std::sqrt((dst.colwise() - mu).squaredNorm() / n);
      if (spread < config_.min_baseline_m) break;
      const auto S = fitCentres(src, dst);
      if (!S) break;
      e.S_E_W = *S;
      e.scale = S->scale;
      e.metric = true;
      e.samples = n;
      break;
    }
  }
  return e;
}

}  // namespace carve::stream
