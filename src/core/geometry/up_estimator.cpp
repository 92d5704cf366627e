#include "carve_ros/core/geometry/up_estimator.h"

#include <algorithm>
#include <cmath>
#include <cstdio>

#include <opencv2/imgproc.hpp>

#include "carve_ros/core/common/error.h"
#include "carve_ros/core/geometry/unprojection.h"

namespace carve::geometry {
namespace {

// The folded (no longer re-posable) evidence: a W-frame cube map of 6 * 32^2 bins (~2.8 degrees).
constexpr int kFoldedBinsPerFace = 32;
// Search: candidate directions ~2 degrees apart over the cap; the bins of all keyframes are first
// merged into a gnomonic grid around the current up of cells ~1.7 degrees wide, so a search costs
// the same for 10 keyframes as for 10,000 (only gathering the bins grows with the map).
constexpr double kCandidateSpacingDeg = 2.0;
constexpr double kMergeCell = 0.03;
constexpr int kMeanShiftPasses = 20;

constexpr double kDegToRad = M_PI / 180.0;

std::string number(double v) {
  char buf[32];
  std::snprintf(buf, sizeof(buf), "%.4g", v);
  return buf;
}

// Empty when T is a finite rigid transform, else what is wrong with it.
std::string rotationProblem(const Eigen::Matrix3d& R) {
  if (!R.allFinite()) return "not finite";
  const double orthogonality = (R.transpose() * R - Eigen::Matrix3d::Identity()).norm();
  if (orthogonality > 1e-6) return "not orthonormal (|R^T R - I| = " + number(orthogonality) + ")";
  if (R.determinant() < 0.0) return "a reflection (det < 0)";
  return {};
}

std::string poseProblem(const Eigen::Isometry3d& T) {
  if (!T.translation().allFinite()) return "translation not finite";
  return rotationProblem(T.linear());
}

// Cube-map bin of a direction: face = dominant axis and its sign, then a per_face^2 grid on it.
int cubeBin(const Eigen::Vector3d& d, int per_face) {
  int axis = 0;
  const Eigen::Vector3d a = d.cwiseAbs();
  if (a.y() > a[axis]) axis = 1;
  if (a.z() > a[axis]) axis = 2;
  const double m = a[axis];
  const int face = 2 * axis + (d[axis] < 0.0 ? 1 : 0);
  const double p = d[(axis + 1) % 3] / m;  // in [-1, 1]
  const double q = d[(axis + 2) % 3] / m;
  const int i = std::clamp(static_cast<int>((p + 1.0) * 0.5 * per_face), 0, per_face - 1);
  const int j = std::clamp(static_cast<int>((q + 1.0) * 0.5 * per_face), 0, per_face - 1);
  return (face * per_face + i) * per_face + j;
}

void addBin(std::vector<UpEstimator::Bin>* bins, int per_face, const Eigen::Vector3d& sum,
            double weight) {
  const double n = sum.norm();
  if (!(n > 0.0) || !(weight > 0.0)) return;
  UpEstimator::Bin& b = (*bins)[cubeBin(sum / n, per_face)];
  b.sx += static_cast<float>(sum.x());
  b.sy += static_cast<float>(sum.y());
  b.sz += static_cast<float>(sum.z());
  b.weight += static_cast<float>(weight);
}

Eigen::Vector3d binSum(const UpEstimator::Bin& b) { return Eigen::Vector3d(b.sx, b.sy, b.sz); }

// Two unit vectors completing `up` (unit) to a right-handed orthonormal basis.
void tangentBasis(const Eigen::Vector3d& up, Eigen::Vector3d* e1, Eigen::Vector3d* e2) {
  const Eigen::Vector3d seed =
      std::abs(up.x()) < 0.9 ? Eigen::Vector3d::UnitX() : Eigen::Vector3d::UnitY();
  *e1 = up.cross(seed).normalized();
  *e2 = up.cross(*e1);
}

double angleDeg(const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
  return std::acos(std::clamp(a.dot(b), -1.0, 1.0)) / kDegToRad;
}

}  // namespace

std::string UpEstimatorConfig::validate() const {
  if (!current_up_W.allFinite() || current_up_W.norm() < 1e-9) {
    return "current_up_W (" + number(current_up_W.x()) + ", " + number(current_up_W.y()) + ", " +
           number(current_up_W.z()) + "), expected finite and non-zero";
  }
  if (pixel_stride < 1) return "pixel_stride " + std::to_string(pixel_stride) + ", expected >= 1";
  if (smoothing_radius_px < 0 || smoothing_radius_px > 64) {
    return "smoothing_radius_px " + std::to_string(smoothing_radius_px) + ", expected 0 .. 64";
  }
  if (normal_baseline_px < 1 || normal_baseline_px > 256) {
    return "normal_baseline_px " + std::to_string(normal_baseline_px) + ", expected 1 .. 256";
  }
  if (!(min_valid_fraction > 0.0 && min_valid_fraction <= 1.0)) {
    return "min_valid_fraction " + number(min_valid_fraction) + ", expected in (0, 1]";
  }
  if (!(max_relative_step > 0.0) || !std::isfinite(max_relative_step)) {
    return "max_relative_step " + number(max_relative_step) + ", expected finite and > 0";
  }
  if (!(max_relative_curvature > 0.0) || !std::isfinite(max_relative_curvature)) {
    return "max_relative_curvature " + number(max_relative_curvature) + ", expected finite and > 0";
  }
  if (!(min_confidence_ratio >= 0.0 && min_confidence_ratio <= 1.0)) {
    return "min_confidence_ratio " + number(min_confidence_ratio) + ", expected in [0, 1]";
  }
  if (!(min_incidence_cos > 0.0 && min_incidence_cos <= 1.0)) {
    return "min_incidence_cos " + number(min_incidence_cos) + ", expected in (0, 1]";
  }
  if (sphere_bins_per_face < 1 || sphere_bins_per_face > 64) {
    return "sphere_bins_per_face " + std::to_string(sphere_bins_per_face) + ", expected 1 .. 64";
  }
  if (max_bins_per_keyframe < 1) {
    return "max_bins_per_keyframe " + std::to_string(max_bins_per_keyframe) + ", expected >= 1";
  }
  if (max_keyframes < 1)
    return "max_keyframes " + std::to_string(max_keyframes) + ", expected >= 1";
  if (!(search_cap_deg > 0.0) || !(mode_cone_deg > 0.0) || !(mode_cone_deg <= 30.0) ||
      !(search_cap_deg + mode_cone_deg < 80.0)) {
    return "search_cap_deg " + number(search_cap_deg) + " / mode_cone_deg " +
           number(mode_cone_deg) + ", expected cap > 0, 0 < cone <= 30 and cap + cone < 80";
  }
  if (!(min_upright_fraction >= 0.0 && min_upright_fraction <= 1.0) ||
      !(upright_margin_deg >= 0.0 && upright_margin_deg < 90.0)) {
    return "min_upright_fraction " + number(min_upright_fraction) + " / upright_margin_deg " +
           number(upright_margin_deg) + ", expected a fraction in [0, 1] and a margin in [0, 90)";
  }
  if (!(relevel_threshold_deg >= 0.0 && relevel_threshold_deg < 90.0)) {
    return "relevel_threshold_deg " + number(relevel_threshold_deg) + ", expected in [0, 90)";
  }
  if (min_keyframes < 1)
    return "min_keyframes " + std::to_string(min_keyframes) + ", expected >= 1";
  if (min_supporting_keyframes < 0) {
    return "min_supporting_keyframes " + std::to_string(min_supporting_keyframes) +
           ", expected >= 0";
  }
  if (!(min_keyframe_fraction >= 0.0 && min_keyframe_fraction <= 1.0)) {
    return "min_keyframe_fraction " + number(min_keyframe_fraction) + ", expected in [0, 1]";
  }
  if (!(min_support >= 0.0) || !std::isfinite(min_support)) {
    return "min_support " + number(min_support) + ", expected finite and >= 0";
  }
  return {};
}

UpEstimator::UpEstimator(const Config& config)
    : config_(config), up_W_(config.current_up_W.normalized()) {
  if (const std::string problem = config_.validate(); !problem.empty()) {
    throw Error("UpEstimatorConfig: " + problem);
  }
}

std::vector<UpEstimator::Bin> UpEstimator::summarise(std::int64_t keyframe_id, const cv::Mat& depth,
                                                     const cv::Mat& confidence,
                                                     const PinholeCamera& camera) const {
  const std::string what = "up estimator keyframe " + std::to_string(keyframe_id);
  if (!camera.valid()) {
    throw Error(what + ": camera (fx " + number(camera.fx) + ", fy " + number(camera.fy) + ", " +
                std::to_string(camera.width) + "x" + std::to_string(camera.height) +
                "), expected positive focal lengths and size");
  }
  if (depth.type() != CV_32FC1 || depth.cols != camera.width || depth.rows != camera.height) {
    throw Error(what + ": depth " + std::to_string(depth.cols) + "x" + std::to_string(depth.rows) +
                " of type " + std::to_string(depth.type()) +
                ", expected CV_32FC1 of the camera's " + std::to_string(camera.width) + "x" +
                std::to_string(camera.height));
  }
  if (!confidence.empty() && (confidence.type() != CV_32FC1 || confidence.size() != depth.size())) {
    throw Error(what + ": confidence " + std::to_string(confidence.cols) + "x" +
                std::to_string(confidence.rows) + " of type " + std::to_string(confidence.type()) +
                ", expected empty or CV_32FC1 of the depth's " + std::to_string(depth.cols) + "x" +
                std::to_string(depth.rows));
  }
  const int H = depth.rows, W = depth.cols;
  const int r = config_.smoothing_radius_px;
  const int b = config_.normal_baseline_px;
  const int stride = config_.pixel_stride;

  // Inverse depth and validity, box-summed: w = sum / count where enough of the window is valid.
  cv::Mat inverse(H, W, CV_32FC1), valid(H, W, CV_32FC1);
  for (int v = 0; v < H; ++v) {
    const float* d = depth.ptr<float>(v);
    float* w = inverse.ptr<float>(v);
    float* m = valid.ptr<float>(v);
    for (int u = 0; u < W; ++u) {
      const bool ok = validDepth(d[u]);
      w[u] = ok ? 1.0f / d[u] : 0.0f;
      m[u] = ok ? 1.0f : 0.0f;
    }
  }
  cv::Mat inverse_sum = inverse, valid_sum = valid;
  if (r > 0) {
    const cv::Size window(2 * r + 1, 2 * r + 1);
    cv::boxFilter(inverse, inverse_sum, CV_32F, window, cv::Point(-1, -1), false,
                  cv::BORDER_CONSTANT);
    cv::boxFilter(valid, valid_sum, CV_32F, window, cv::Point(-1, -1), false, cv::BORDER_CONSTANT);
  }
  const float min_count =
      static_cast<float>(config_.min_valid_fraction * (2 * r + 1) * (2 * r + 1)) - 1e-3f;
  auto smoothed = [&](int u, int v) -> double {
    const float count = valid_sum.at<float>(v, u);
    if (count < min_count || !(count > 0.0f)) return 0.0;
    return inverse_sum.at<float>(v, u) / count;
  };

  // The confidence floor: a ratio of the median over the sampled pixels with depth.
  double min_confidence = 0.0;
  if (!confidence.empty() && config_.min_confidence_ratio > 0.0) {
    std::vector<float> values;
    for (int v = b; v + b < H; v += stride) {
      for (int u = b; u + b < W; u += stride) {
        const float c = confidence.at<float>(v, u);
        if (validDepth(depth.at<float>(v, u)) && std::isfinite(c)) values.push_back(c);
      }
    }
    if (!values.empty()) {
      auto mid = values.begin() + values.size() / 2;
      std::nth_element(values.begin(), mid, values.end());
      min_confidence = config_.min_confidence_ratio * std::max(0.0f, *mid);
    }
  }

  const int per_face = config_.sphere_bins_per_face;
  std::vector<Eigen::Vector4d> histogram(6 * per_face * per_face, Eigen::Vector4d::Zero());
  double total = 0.0;
  const double inv_fxfy = 1.0 / (camera.fx * camera.fy);
  for (int v = b; v + b < H; v += stride) {
    for (int u = b; u + b < W; u += stride) {
      if (!validDepth(depth.at<float>(v, u))) continue;
      double conf = 1.0;
      if (!confidence.empty()) {
        conf = confidence.at<float>(v, u);
        if (!std::isfinite(conf) || conf < min_confidence || !(conf > 0.0)) continue;
      }
      const double w0 = smoothed(u, v);
      const double wl = smoothed(u - b, v), wr = smoothed(u + b, v);
      const double wt = smoothed(u, v - b), wb = smoothed(u, v + b);
      if (!(w0 > 0.0 && wl > 0.0 && wr > 0.0 && wt > 0.0 && wb > 0.0)) continue;
      const double step = config_.max_relative_step * w0;
      if (std::abs(wl - w0) > step || std::abs(wr - w0) > step || std::abs(wt - w0) > step ||
          std::abs(wb - w0) > step) {
        continue;
      }
      const double bend = config_.max_relative_curvature * w0;
      if (std::abs(wl + wr - 2.0 * w0) > bend || std::abs(wt + wb - 2.0 * w0) > bend) continue;
      // On a plane n.X = c, w = 1/depth = n.ray(u, v) / c is affine in (u, v): its gradient gives
      // n up to scale, and N.ray = w0 for the unnormalised N below.
      const double gu = (wr - wl) / (2.0 * b), gv = (wb - wt) / (2.0 * b);
      const Eigen::Vector3d N(camera.fx * gu, camera.fy * gv,
                              w0 - gu * (u - camera.cx) - gv * (v - camera.cy));
      const double N_norm = N.norm();
      if (!(N_norm > 0.0)) continue;
      const Eigen::Vector3d ray = camera.ray(u, v);
      const double ray_norm = ray.norm();
      const double incidence_cos = std::max(config_.min_incidence_cos, w0 / (N_norm * ray_norm));
      // Footprint: depth^2 * cos(off-axis) / (fx fy cos(incidence)), depth = 1 / w0.
      const double area = inv_fxfy / (w0 * w0 * ray_norm * incidence_cos);
      const double weight = area * conf;
      const Eigen::Vector3d n = -N / N_norm;  // facing the camera
      Eigen::Vector4d& bin = histogram[cubeBin(n, per_face)];
      bin.head<3>() += weight * n;
      bin(3) += weight;
      total += weight;
    }
  }
  std::vector<Bin> bins;
  if (!(total > 0.0)) return bins;
  for (const auto& h : histogram) {
    if (!(h(3) > 0.0)) continue;
    const Eigen::Vector4d n = h / total;
    bins.push_back(Bin{static_cast<float>(n(0)), static_cast<float>(n(1)), static_cast<float>(n(2)),
                       static_cast<float>(n(3))});
  }
  const std::size_t keep = static_cast<std::size_t>(config_.max_bins_per_keyframe);
  if (bins.size() > keep) {
    std::nth_element(bins.begin(), bins.begin() + keep, bins.end(),
                     [](const Bin& a, const Bin& c) { return a.weight > c.weight; });
    bins.resize(keep);
  }
  bins.shrink_to_fit();
  return bins;
}

void UpEstimator::addKeyframe(std::int64_t keyframe_id, const cv::Mat& depth,
                              const cv::Mat& confidence, const PinholeCamera& camera,
                              const Eigen::Isometry3d& T_W_C) {
  if (const std::string problem = poseProblem(T_W_C); !problem.empty()) {
    throw Error("up estimator keyframe " + std::to_string(keyframe_id) + ": pose T_W_C is " +
                problem + ", expected a rigid transform");
  }
  std::vector<Bin> bins = summarise(keyframe_id, depth, confidence, camera);
  cached_.reset();
  auto it = keyframes_.find(keyframe_id);
  if (it != keyframes_.end()) {
    it->second.R_W_C = T_W_C.linear();
    it->second.bins_C = std::move(bins);
    return;
  }
  keyframes_.emplace(keyframe_id, Keyframe{T_W_C.linear(), std::move(bins)});
  order_.push_back(keyframe_id);
  while (keyframes_.size() > static_cast<std::size_t>(config_.max_keyframes)) foldOldest();
}

void UpEstimator::foldOldest() {
  const std::int64_t id = order_.front();
  order_.pop_front();
  const auto it = keyframes_.find(id);
  if (it == keyframes_.end()) return;
  addToFolded(it->second.R_W_C, it->second.bins_C);
  keyframes_.erase(it);
  ++folded_keyframes_;
}

void UpEstimator::addToFolded(const Eigen::Matrix3d& R_W_C, const std::vector<Bin>& bins) {
  if (folded_W_.empty()) folded_W_.resize(6 * kFoldedBinsPerFace * kFoldedBinsPerFace);
  for (const Bin& bin : bins)
    addBin(&folded_W_, kFoldedBinsPerFace, R_W_C * binSum(bin), bin.weight);
}

bool UpEstimator::updatePose(std::int64_t keyframe_id, const Eigen::Isometry3d& T_W_C) {
  if (const std::string problem = poseProblem(T_W_C); !problem.empty()) {
    throw Error("up estimator keyframe " + std::to_string(keyframe_id) + ": pose T_W_C is " +
                problem + ", expected a rigid transform");
  }
  const auto it = keyframes_.find(keyframe_id);
  if (it == keyframes_.end()) return false;
  it->second.R_W_C = T_W_C.linear();
  cached_.reset();
  return true;
}

bool UpEstimator::removeKeyframe(std::int64_t keyframe_id) {
  const auto it = keyframes_.find(keyframe_id);
  if (it == keyframes_.end()) return false;
  keyframes_.erase(it);
  order_.erase(std::find(order_.begin(), order_.end(), keyframe_id));
  cached_.reset();
  return true;
}

void UpEstimator::reset() {
  keyframes_.clear();
  order_.clear();
  folded_W_.clear();
  folded_W_.shrink_to_fit();
  folded_keyframes_ = 0;
  cached_.reset();
}

void UpEstimator::applyCorrection(const Eigen::Matrix3d& R_Wp_W) {
  if (const std::string problem = rotationProblem(R_Wp_W); !problem.empty()) {
    throw Error("up estimator correction R_Wp_W is " + problem + ", expected a rotation");
  }
  for (auto& [id, keyframe] : keyframes_) keyframe.R_W_C = R_Wp_W * keyframe.R_W_C;
  if (!folded_W_.empty()) {
    const std::vector<Bin> old = std::move(folded_W_);
    folded_W_.assign(old.size(), Bin{});
    for (const Bin& bin : old) {
      if (bin.weight > 0.0f)
        addBin(&folded_W_, kFoldedBinsPerFace, R_Wp_W * binSum(bin), bin.weight);
    }
  }
  cached_.reset();
}

UpEstimate UpEstimator::estimate() const {
  if (cached_) return *cached_;
  UpEstimate result;
  result.up_W = up_W_;
  result.keyframes = static_cast<int>(keyframes_.size()) + folded_keyframes_;

  const double cap = config_.search_cap_deg * kDegToRad;
  const double cone = config_.mode_cone_deg * kDegToRad;
  const double gather_cos = std::cos(cap + cone);
  const double cone_cos = std::cos(cone);
  Eigen::Vector3d e1, e2;
  tangentBasis(up_W_, &e1, &e2);

  // 1. Every bin near the cap, turned into the up hemisphere, merged into a gnomonic grid.
  const double half = std::tan(cap + cone);
  const int cells = static_cast<int>(std::ceil(2.0 * half / kMergeCell));
  std::vector<Eigen::Vector4d> grid(static_cast<std::size_t>(cells) * cells,
                                    Eigen::Vector4d::Zero());
  auto gather = [&](Eigen::Vector3d sum, double weight) {
    const double n = sum.norm();
    if (!(n > 0.0) || !(weight > 0.0)) return;
    double c = sum.dot(up_W_) / n;
    if (c < 0.0) {
      if (config_.upright_cameras) return;  // faces down: a ceiling, or a wall seen from above
      sum = -sum;
      c = -c;
    }
    if (c < gather_cos) return;
    const Eigen::Vector3d d = sum / n;
    const int i = std::clamp(static_cast<int>((d.dot(e1) / c + half) / kMergeCell), 0, cells - 1);
    const int j = std::clamp(static_cast<int>((d.dot(e2) / c + half) / kMergeCell), 0, cells - 1);
    grid[static_cast<std::size_t>(i) * cells + j] +=
        Eigen::Vector4d(sum.x(), sum.y(), sum.z(), weight);
  };
  for (const auto& [id, keyframe] : keyframes_) {
    for (const Bin& bin : keyframe.bins_C) gather(keyframe.R_W_C * binSum(bin), bin.weight);
  }
  for (const Bin& bin : folded_W_) gather(binSum(bin), bin.weight);
  struct Merged {
    Eigen::Vector3d dir, sum;
    double weight;
  };
  std::vector<Merged> merged;
  for (const auto& g : grid) {
    if (!(g(3) > 0.0)) continue;
    const Eigen::Vector3d sum = g.head<3>();
    if (!(sum.norm() > 0.0)) continue;
    merged.push_back(Merged{sum.normalized(), sum, g(3)});
  }
  if (merged.empty()) {
    cached_ = result;
    return result;
  }

  // 2. The fullest direction over a Fibonacci lattice of the cap (and the current up itself).
  auto support = [&](const Eigen::Vector3d& d) {
    double s = 0.0;
    for (const auto& m : merged) s += m.dir.dot(d) >= cone_cos ? m.weight : 0.0;
    return s;
  };
  // The live keyframes' image-up axes in W, for the upright-camera prior.
  std::vector<Eigen::Vector3d> image_up;
  if (config_.upright_cameras) {
    image_up.reserve(keyframes_.size());
    for (const auto& [id, keyframe] : keyframes_) image_up.push_back(-keyframe.R_W_C.col(1));
  }
  const double upright_sin = std::sin(config_.upright_margin_deg * kDegToRad);
  auto upright = [&](const Eigen::Vector3d& d) {
    if (image_up.empty()) return true;
    std::size_t n = 0;
    for (const auto& y : image_up) n += y.dot(d) >= upright_sin ? 1 : 0;
    return static_cast<double>(n) >= config_.min_upright_fraction * image_up.size();
  };
  Eigen::Vector3d best = up_W_;
  double best_support = upright(best) ? support(best) : 0.0;
  const double spacing = kCandidateSpacingDeg * kDegToRad;
  const double cap_cos = std::cos(cap);
  const int candidates =
      std::max(1, static_cast<int>(std::ceil(2.0 * M_PI * (1.0 - cap_cos) / (spacing * spacing))));
  const double golden = M_PI * (3.0 - std::sqrt(5.0));
  for (int k = 0; k < candidates; ++k) {
    const double z = 1.0 - (1.0 - cap_cos) * (k + 0.5) / candidates;
    const double rho = std::sqrt(std::max(0.0, 1.0 - z * z));
    const Eigen::Vector3d d =
        z * up_W_ + rho * std::cos(golden * k) * e1 + rho * std::sin(golden * k) * e2;
    const double s = support(d);
    if (s > best_support && upright(d)) {
      best = d;
      best_support = s;
    }
  }
  if (!(best_support > 0.0)) {
    cached_ = result;
    return result;
  }

  // 3. Mean shift within the cone to the centre of the mode.
  for (int pass = 0; pass < kMeanShiftPasses; ++pass) {
    Eigen::Vector3d sum = Eigen::Vector3d::Zero();
    for (const auto& m : merged) {
      if (m.dir.dot(best) >= cone_cos) sum += m.sum;
    }
    if (!(sum.norm() > 0.0)) break;
    const Eigen::Vector3d next = sum.normalized();
    const bool converged = next.dot(best) > 1.0 - 1e-12;
    best = next;
    if (converged) break;
  }
  result.up_W = best;
  result.angle_to_current_deg = angleDeg(best, up_W_);

  // 4. Support, from the keyframes' own bins.
  auto in_mode = [&](const Eigen::Vector3d& sum) {
    const double n = sum.norm();
    const double c = config_.upright_cameras ? sum.dot(best) : std::abs(sum.dot(best));
    return n > 0.0 && c >= cone_cos * n;
  };
  for (const auto& [id, keyframe] : keyframes_) {
    double fraction = 0.0;
    for (const Bin& bin : keyframe.bins_C) {
      if (in_mode(keyframe.R_W_C * binSum(bin))) fraction += bin.weight;
    }
    result.support += fraction;
    if (fraction >= config_.min_keyframe_fraction && fraction > 0.0) ++result.supporting_keyframes;
  }
  for (const Bin& bin : folded_W_) {
    if (bin.weight > 0.0f && in_mode(binSum(bin))) result.support += bin.weight;
  }
  cached_ = result;
  return result;
}

std::optional<Eigen::Matrix3d> UpEstimator::proposeRelevel() const {
  const UpEstimate e = estimate();
  if (!(e.angle_to_current_deg > config_.relevel_threshold_deg) ||
      e.keyframes < config_.min_keyframes ||
      e.supporting_keyframes < config_.min_supporting_keyframes ||
      e.support < config_.min_support) {
    return std::nullopt;
  }
  return Eigen::Quaterniond::FromTwoVectors(e.up_W, up_W_).normalized().toRotationMatrix();
}

std::size_t UpEstimator::memoryBytes() const {
  // Per live keyframe: its bins, the map node (key, value, next pointer, cached hash), the
  // bucket pointer and the order entry.
  constexpr std::size_t kNode = sizeof(std::int64_t) + sizeof(Keyframe) + 2 * sizeof(void*);
  std::size_t bytes = folded_W_.capacity() * sizeof(Bin);
  for (const auto& [id, keyframe] : keyframes_) {
    bytes +=
        kNode + sizeof(void*) + sizeof(std::int64_t) + keyframe.bins_C.capacity() * sizeof(Bin);
  }
  return bytes;
}

}  // namespace carve::geometry
