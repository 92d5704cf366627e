#include "carve_ros/core/stream/window_aligner.h"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <limits>
#include <sstream>
#include <utility>

#include "carve_ros/core/common/enum_names.h"
#include "carve_ros/core/common/error.h"
#include "carve_ros/core/geometry/order_statistics.h"
#include "carve_ros/core/geometry/robust_sim3.h"
#include "carve_ros/core/geometry/rotation.h"
#include "carve_ros/core/geometry/unprojection.h"
#include "carve_ros/core/geometry/weighted_median.h"

namespace carve::stream {

const std::vector<std::pair<std::string, AlignMethod>>& alignMethodNames() {
  static const std::vector<std::pair<std::string, AlignMethod>> kNames = {
      {"median_scale_points", AlignMethod::kMedianScalePoints},
      {"median_scale_poses", AlignMethod::kMedianScalePoses},
      {"sim3_umeyama_irls", AlignMethod::kSim3UmeyamaIrls}};
  return kNames;
}

AlignMethod alignMethodFromName(const std::string& name) {
  return enumFromName(alignMethodNames(), name, "alignment method");
}

std::string alignMethodName(AlignMethod method) { return enumName(alignMethodNames(), method); }

std::string WindowAlignerConfig::validate() const {
  std::ostringstream why;
  if (irls_iterations < 1) why << "irls_iterations must be >= 1, got " << irls_iterations << "; ";
  if (irls_sample < 0) why << "irls_sample must be >= 0, got " << irls_sample << "; ";
  if (!(loss_scale_k > 0.0)) why << "loss_scale_k must be > 0, got " << loss_scale_k << "; ";
  if (!(min_relative_confidence >= 0.0)) {
    why << "min_relative_confidence must be >= 0, got " << min_relative_confidence << "; ";
  }
  if (!(inlier_relative_depth > 0.0)) {
    why << "inlier_relative_depth must be > 0, got " << inlier_relative_depth << "; ";
  }
  if (pixel_stride < 1) why << "pixel_stride must be >= 1, got " << pixel_stride << "; ";
  if (min_inliers < 3) why << "min_inliers must be >= 3, got " << min_inliers << "; ";
  if (!(min_inlier_fraction >= 0.0 && min_inlier_fraction <= 1.0)) {
    why << "min_inlier_fraction must be in [0, 1], got " << min_inlier_fraction << "; ";
  }
  if (!(max_relative_residual > 0.0)) {
    why << "max_relative_residual must be > 0, got " << max_relative_residual << "; ";
  }
  if (!(max_scale_jump >= 1.0))
    why << "max_scale_jump must be >= 1, got " << max_scale_jump << "; ";
  if (!(max_pose_rotation_deg > 0.0)) {
    why << "max_pose_rotation_deg must be > 0, got " << max_pose_rotation_deg << "; ";
  }
  if (!(max_pose_translation_rel > 0.0)) {
    why << "max_pose_translation_rel must be > 0, got " << max_pose_translation_rel << "; ";
  }
  return why.str();
}

namespace {

struct RatioItem {
  double ratio;
  double weight;
  int index;
};

}  // namespace

// Column i of src / dst and entry i of the other arrays describe one pixel of a shared frame.
// Sized to the window's correspondences; their capacity stays from window to window.
struct WindowAlignerWorkspace {
  std::vector<double> src;  // 3 x n column-major: window frame
  std::vector<double> dst;  // 3 x n column-major: global frame
  std::vector<double> weight;
  std::vector<double> ratio;  // global depth / window depth
  std::vector<double> depth_global;
  std::vector<double> scratch;  // medians
  geometry::SelectBuffers<double> select;
  std::vector<RatioItem> order;  // SortedRatios
  std::vector<std::uint64_t> order_keys[2];
  std::vector<char> inlier;
  geometry::RobustSim3Workspace fit[2];  // the first fit and the refit
};

namespace {

// geometry::median(values), by selection; lo and hi: the least and greatest value.
double medianOf(const std::vector<double>& values, double lo, double hi,
                geometry::SelectBuffers<double>* buffers) {
  const std::size_t n = values.size();
  if (n == 0) return std::numeric_limits<double>::quiet_NaN();
  // Odd: the middle value; even: the mean of the two middle ones.
  const std::size_t k = n % 2 == 1 ? n / 2 : n / 2 - 1;
  double low = 0.0, high = 0.0;
  if (!geometry::selectPair(values.data(), n, k, lo, hi, buffers, &low, &high)) {
    return geometry::median(values);
  }
  return n % 2 == 1 ? low : 0.5 * (low + high);
}

double medianConfidence(const cv::Mat& conf, const cv::Mat& depth, int stride,
                        WindowAlignerWorkspace* ws) {
  std::vector<double>& values = ws->scratch;
  values.resize(static_cast<std::size_t>((conf.rows + stride - 1) / stride) *
                static_cast<std::size_t>((conf.cols + stride - 1) / stride));
  std::size_t n = 0;
  float lo = std::numeric_limits<float>::infinity(), hi = -lo;
  for (int v = 0; v < conf.rows; v += stride) {
    const float* c = conf.ptr<float>(v);
    const float* d = depth.ptr<float>(v);
    for (int u = 0; u < conf.cols; u += stride) {
      // Written always, kept when taken: no branch to mispredict.
      const bool take = geometry::validDepth(d[u]) && std::isfinite(c[u]);
      values[n] = c[u];
      n += take ? 1 : 0;
      lo = std::min(lo, take ? c[u] : lo);
      hi = std::max(hi, take ? c[u] : hi);
    }
  }
  values.resize(n);
  return medianOf(values, lo, hi, &ws->select);
}

// Views of the workspace's correspondences.
struct Correspondences {
  Eigen::Map<const Eigen::Matrix3Xd> src;
  Eigen::Map<const Eigen::Matrix3Xd> dst;
  Eigen::Map<const Eigen::VectorXd> weight;
  Eigen::Index size() const { return src.cols(); }
};

void checkFrame(const AnchorFrame& a, const engine::FramePrediction& p, std::size_t i) {
  const auto bad = [&](const std::string& what) {
    std::ostringstream why;
    why << "WindowAligner: shared frame " << i << " (keyframe " << a.keyframe_id << "): " << what;
    throw Error(why.str());
  };
  if (a.depth.type() != CV_32FC1 || p.depth.type() != CV_32FC1) bad("depth maps must be CV_32FC1");
  if (a.depth.size() != p.depth.size()) {
    std::ostringstream s;
    s << "expected the window's depth at the anchor's size " << a.depth.cols << "x" << a.depth.rows
      << ", got " << p.depth.cols << "x" << p.depth.rows;
    bad(s.str());
  }
  if (a.confidence.size() != a.depth.size() || p.depth_conf.size() != p.depth.size() ||
      a.confidence.type() != CV_32FC1 || p.depth_conf.type() != CV_32FC1) {
    bad("confidence maps must be CV_32FC1 of the depth's size");
  }
  if (!a.camera.valid()) bad("the anchor's camera is not valid");
}

// Calls f(u, v, da, dp, ca, cp) for each sampled pixel of a shared frame that both windows
// trust: valid depth in both, confidence above both thresholds.
template <typename F>
void forEachCorrespondence(const AnchorFrame& a, const engine::FramePrediction& p, int stride,
                           double min_a, double min_p, F&& f) {
  for (int v = 0; v < a.depth.rows; v += stride) {
    const float* da = a.depth.ptr<float>(v);
    const float* dp = p.depth.ptr<float>(v);
    const float* ca = a.confidence.ptr<float>(v);
    const float* cp = p.depth_conf.ptr<float>(v);
    for (int u = 0; u < a.depth.cols; u += stride) {
      if (!geometry::validDepth(da[u]) || !geometry::validDepth(dp[u])) continue;
      if (!(ca[u] > min_a) || !(cp[u] > min_p)) continue;
      f(u, v, da[u], dp[u], ca[u], cp[u]);
    }
  }
}

Correspondences collect(const std::vector<AnchorFrame>& anchors,
                        const std::vector<engine::FramePrediction>& shared,
                        const WindowAlignerConfig& config, WindowAlignerWorkspace* ws) {
  const int stride = config.pixel_stride;
  std::size_t bound = 0;  // sampled pixels: at least as many as correspondences
  for (std::size_t j = 0; j < anchors.size(); ++j) {
    checkFrame(anchors[j], shared[j], j);
    const cv::Mat& depth = anchors[j].depth;
    bound += static_cast<std::size_t>((depth.rows + stride - 1) / stride) *
             static_cast<std::size_t>((depth.cols + stride - 1) / stride);
  }
  // Written in place (one pass over the pixels), then cut to the count.
  ws->src.resize(3 * bound);
  ws->dst.resize(3 * bound);
  ws->weight.resize(bound);
  ws->ratio.resize(bound);
  ws->depth_global.resize(bound);
  double* src = ws->src.data();
  double* dst = ws->dst.data();
  std::size_t n = 0;
  for (std::size_t j = 0; j < anchors.size(); ++j) {
    const AnchorFrame& a = anchors[j];
    const engine::FramePrediction& p = shared[j];
    const double min_a =
        config.min_relative_confidence * medianConfidence(a.confidence, a.depth, stride, ws);
    const double min_p =
        config.min_relative_confidence * medianConfidence(p.depth_conf, p.depth, stride, ws);
    const Eigen::Isometry3d T_L_C = geometry::poseFromCameraFromWorld(p.T_C_W);
    // The same rays (the anchor's intrinsics) for both windows: each window's own FoV estimate
    // differs by a few percent, which would otherwise bend the scale.
    const geometry::PixelRays rays(a.camera, a.depth.cols, a.depth.rows);
    forEachCorrespondence(
        a, p, stride, min_a, min_p, [&](int u, int v, float da, float dp, float ca, float cp) {
          Eigen::Map<Eigen::Vector3d>(dst + 3 * n) = a.T_W_C * rays.point(u, v, da);
          Eigen::Map<Eigen::Vector3d>(src + 3 * n) = T_L_C * rays.point(u, v, dp);
          ws->weight[n] = std::sqrt(static_cast<double>(ca) * cp);
          ws->ratio[n] = static_cast<double>(da) / dp;
          ws->depth_global[n] = da;
          ++n;
        });
  }
  ws->src.resize(3 * n);
  ws->dst.resize(3 * n);
  ws->weight.resize(n);
  ws->ratio.resize(n);
  ws->depth_global.resize(n);
  const auto count = static_cast<Eigen::Index>(n);
  return Correspondences{Eigen::Map<const Eigen::Matrix3Xd>(src, 3, count),
                         Eigen::Map<const Eigen::Matrix3Xd>(dst, 3, count),
                         Eigen::Map<const Eigen::VectorXd>(ws->weight.data(), count)};
}

// The depth ratios with their weights, sorted once for the two weighted medians of
// kMedianScalePoints. Same order and sums as geometry::weightedMedian (items sorted by
// (value, weight), the total summed in input order), so the results are the same. Sorts
// (ratio, weight, index) items in one array: a window has ~50k correspondences.
class SortedRatios {
 public:
  // items: a buffer it fills; keys, scratch: buffers it may use.
  SortedRatios(const std::vector<double>& ratio, const std::vector<double>& weight,
               std::vector<RatioItem>* items, std::vector<std::uint64_t>* keys,
               std::vector<std::uint64_t>* scratch)
      : ratio_(ratio), weight_(weight), items_(*items) {
    // (upper 32 bits of the ratio, index) of the used inputs, in input order.
    keys->clear();
    bool positive = true;
    for (std::size_t i = 0; i < ratio.size(); ++i) {
      if (!used(i)) continue;
      keys->push_back(static_cast<std::uint64_t>(high(ratio[i])) << 32 | i);
      positive = positive && ratio[i] > 0.0;
    }
    const auto before = [](const RatioItem& a, const RatioItem& b) {
      return a.ratio < b.ratio || (a.ratio == b.ratio && a.weight < b.weight);
    };
    // Depth ratios are > 0: their bits order as they do. A radix sort of the keys on the upper
    // 32 bits (sign, exponent, 20 mantissa bits) takes a fifth of std::sort's time; the few
    // runs that tie there are then sorted in full, by (ratio, weight). Items that tie on both
    // are interchangeable (the medians read only ratio and weight, and a kept item's values are
    // the same whichever of them comes first).
    if (positive) radixSortOnHigh(keys, scratch);
    items_.resize(keys->size());
    for (std::size_t j = 0; j < keys->size(); ++j) {
      const std::uint32_t i = static_cast<std::uint32_t>((*keys)[j]);
      items_[j] = {ratio[i], weight[i], static_cast<int>(i)};
    }
    if (!positive) {
      std::sort(items_.begin(), items_.end(), before);
      return;
    }
    for (std::size_t j = 0; j + 1 < keys->size();) {
      std::size_t end = j + 1;
      while (end < keys->size() && ((*keys)[end] >> 32) == ((*keys)[j] >> 32)) ++end;
      if (end - j > 1) std::sort(items_.begin() + j, items_.begin() + end, before);
      j = end;
    }
  }

  // Weighted median over the correspondences i with keep[i] (all when keep is empty).
  double median(const std::vector<char>& keep) const {
    const auto kept = [&](std::size_t i) { return keep.empty() || keep[i]; };
    double total = 0.0;
    for (std::size_t i = 0; i < ratio_.size(); ++i) {
      if (kept(i) && used(i)) total += weight_[i];
    }
    const double half = 0.5 * total;
    double acc = 0.0;
    const RatioItem* last = nullptr;
    for (const RatioItem& item : items_) {
      if (!kept(item.index)) continue;
      // Exactly half the weight below: every point between this and the next minimises.
      if (last && std::abs(acc - half) <= 1e-12 * total) return 0.5 * (last->ratio + item.ratio);
      if (last && acc > half) return last->ratio;
      acc += item.weight;
      last = &item;
    }
    return last ? last->ratio : std::numeric_limits<double>::quiet_NaN();
  }

 private:
  // The upper 32 bits of a double.
  static std::uint32_t high(double x) {
    std::uint64_t bits;
    std::memcpy(&bits, &x, sizeof(bits));
    return static_cast<std::uint32_t>(bits >> 32);
  }

  // Stable LSD radix sort of keys on their upper 32 bits (11 bits a pass), skipping the passes
  // where every key has the same digit.
  static void radixSortOnHigh(std::vector<std::uint64_t>* keys,
                              std::vector<std::uint64_t>* scratch) {
    constexpr int kBits = 11, kDigits = 1 << kBits, kPasses = (32 + kBits - 1) / kBits;
    const auto digit = [](std::uint64_t key, int pass) {
      return static_cast<std::size_t>((key >> (32 + pass * kBits)) & (kDigits - 1));
    };
    std::vector<std::uint32_t> counts(static_cast<std::size_t>(kPasses) * kDigits, 0);
    for (const std::uint64_t key : *keys) {
      for (int pass = 0; pass < kPasses; ++pass) ++counts[pass * kDigits + digit(key, pass)];
    }
    scratch->resize(keys->size());
    std::vector<std::uint64_t>* from = keys;
    std::vector<std::uint64_t>* to = scratch;
    for (int pass = 0; pass < kPasses; ++pass) {
      std::uint32_t* count = &counts[pass * kDigits];
      if (std::find(count, count + kDigits, keys->size()) != count + kDigits) continue;
      std::uint32_t offset = 0;
      for (int d = 0; d < kDigits; ++d) offset += std::exchange(count[d], offset);
      for (const std::uint64_t key : *from) (*to)[count[digit(key, pass)]++] = key;
      std::swap(from, to);
    }
    if (from != keys) keys->swap(*from);
  }

  // The inputs geometry::weightedMedian keeps.
  bool used(std::size_t i) const {
    const double w = weight_[i];
    return w > 0.0 && std::isfinite(w) && std::isfinite(ratio_[i]);
  }
  const std::vector<double>& ratio_;
  const std::vector<double>& weight_;
  std::vector<RatioItem>& items_;  // used inputs sorted by (ratio, weight)
};

// S_W_L from the shared frames' poses under a given scale: per frame R = R_W_C R_L_C^T,
// t = t_W_C - s R t_L_C, averaged.
geometry::Sim3 fromPoses(const std::vector<AnchorFrame>& anchors,
                         const std::vector<engine::FramePrediction>& shared, double scale) {
  std::vector<Eigen::Matrix3d> rotations;
  const std::vector<double> ones(anchors.size(), 1.0);
  for (std::size_t j = 0; j < anchors.size(); ++j) {
    const Eigen::Isometry3d T_L_C = geometry::poseFromCameraFromWorld(shared[j].T_C_W);
    rotations.push_back(anchors[j].T_W_C.linear() * T_L_C.linear().transpose());
  }
  geometry::Sim3 S;
  S.scale = scale;
  S.R = geometry::averageRotations(rotations, ones);
  Eigen::Vector3d t = Eigen::Vector3d::Zero();
  for (std::size_t j = 0; j < anchors.size(); ++j) {
    const Eigen::Isometry3d T_L_C = geometry::poseFromCameraFromWorld(shared[j].T_C_W);
    t += anchors[j].T_W_C.translation() - scale * (S.R * T_L_C.translation());
  }
  S.t = t / static_cast<double>(anchors.size());
  return S;
}

// The residuals of a transform that is kept as it is.
void scoreOnly(const Correspondences& c, const geometry::Sim3& S, std::vector<double>* residuals) {
  residuals->resize(static_cast<std::size_t>(c.size()));
  for (Eigen::Index i = 0; i < c.size(); ++i) {
    (*residuals)[i] = (c.dst.col(i) - S.apply(c.src.col(i))).norm();
  }
}

}  // namespace

WindowAligner::WindowAligner(const Config& config)
    : config_(config), workspace_(std::make_unique<WindowAlignerWorkspace>()) {
  if (const std::string err = config_.validate(); !err.empty()) {
    throw Error("WindowAlignerConfig: " + err);
  }
}

WindowAligner::WindowAligner(const WindowAligner& other) : WindowAligner(other.config_) {}

WindowAligner::~WindowAligner() = default;

AlignmentReport WindowAligner::align(const std::vector<AnchorFrame>& anchors,
                                     const std::vector<engine::FramePrediction>& shared,
                                     std::optional<double> previous_scale) const {
  if (anchors.size() != shared.size()) {
    std::ostringstream why;
    why << "WindowAligner: expected one anchor per shared frame, got " << anchors.size()
        << " anchors and " << shared.size() << " frames";
    throw Error(why.str());
  }
  AlignmentReport report;
  report.method = config_.method;
  report.shared_frames = static_cast<int>(anchors.size());
  if (anchors.empty()) {
    report.reason = "no shared frames";
    return report;
  }
  // The reused buffers, or fresh ones while another call holds them.
  std::unique_lock<std::mutex> lock(workspace_mutex_, std::try_to_lock);
  std::unique_ptr<WindowAlignerWorkspace> own;
  if (!lock.owns_lock()) own = std::make_unique<WindowAlignerWorkspace>();
  WindowAlignerWorkspace& ws = own ? *own : *workspace_;

  const Correspondences c = collect(anchors, shared, config_, &ws);
  const int n = static_cast<int>(c.size());
  report.correspondences = n;
  if (n < config_.min_inliers) {
    report.reason = "too few correspondences: " + std::to_string(n) + " < " +
                    std::to_string(config_.min_inliers);
    return report;
  }
  const auto& src = c.src;
  const auto& dst = c.dst;
  const auto& prior = c.weight;
  const std::vector<double>& depth_global = ws.depth_global;
  double lo = std::numeric_limits<double>::infinity(), hi = -lo;
  for (const double d : depth_global) {
    lo = std::min(lo, d);
    hi = std::max(hi, d);
  }
  const double median_depth = medianOf(depth_global, lo, hi, &ws.select);
  const SortedRatios ratios(ws.ratio, ws.weight, &ws.order, &ws.order_keys[0], &ws.order_keys[1]);
  const double s0 = ratios.median({});
  if (!(s0 > 0.0) || !std::isfinite(s0)) {
    report.reason = "no valid depth ratio";
    return report;
  }
  const geometry::Sim3 initial = fromPoses(anchors, shared, s0);

  geometry::RobustSim3Config robust;
  robust.loss = config_.loss;
  robust.max_iterations = config_.irls_iterations;
  robust.loss_scale_k = config_.loss_scale_k;
  robust.iteration_sample = config_.irls_sample;
  geometry::RobustSim3Result fit;
  // The residuals of fit.transform.
  const std::vector<double>* residuals = &ws.fit[0].residuals;
  switch (config_.method) {
    case AlignMethod::kMedianScalePoints: {
      robust.mode = geometry::UmeyamaMode::kFixedScale;
      fit = geometry::robustUmeyama(src, dst, prior, initial, robust, &ws.fit[0]);
      if (fit.ok) {
        // Re-take the median ratio over the inliers only, then settle R, t under it.
        ws.inlier.resize(n);
        for (int i = 0; i < n; ++i) {
          ws.inlier[i] = (*residuals)[i] <= config_.inlier_relative_depth * depth_global[i];
        }
        const double s1 = ratios.median(ws.inlier);
        if (s1 > 0.0 && std::isfinite(s1)) {
          geometry::Sim3 start = fit.transform;
          start.scale = s1;
          const auto refit = geometry::robustUmeyama(src, dst, prior, start, robust, &ws.fit[1]);
          if (refit.ok) {
            fit = refit;
            residuals = &ws.fit[1].residuals;
          }
        }
      }
      break;
    }
    case AlignMethod::kMedianScalePoses:
      fit.ok = true;
      fit.transform = initial;
      scoreOnly(c, initial, &ws.fit[0].residuals);
      break;
    case AlignMethod::kSim3UmeyamaIrls:
      robust.mode = geometry::UmeyamaMode::kSim3;
      fit = geometry::robustUmeyama(src, dst, prior, initial, robust, &ws.fit[0]);
      break;
  }
  if (!fit.ok) {
    report.reason = "degenerate correspondences (closed form failed)";
    return report;
  }
  report.S_W_L = fit.transform;
  double sum_sq = 0.0;
  for (int i = 0; i < n; ++i) {
    const double r = (*residuals)[i];
    if (r <= config_.inlier_relative_depth * depth_global[i]) {
      ++report.inliers;
      sum_sq += r * r;
    }
  }
  report.inlier_fraction = static_cast<double>(report.inliers) / n;
  report.residual = report.inliers > 0 ? std::sqrt(sum_sq / report.inliers) : 0.0;
  report.relative_residual = report.residual / median_depth;
  if (previous_scale && *previous_scale > 0.0) {
    report.scale_jump = fit.transform.scale / *previous_scale;
  }
  for (std::size_t j = 0; j < anchors.size(); ++j) {
    const Eigen::Isometry3d T_W_C =
        fit.transform.applyToPose(geometry::poseFromCameraFromWorld(shared[j].T_C_W));
    report.pose_rotation_deg = std::max(
        report.pose_rotation_deg,
        geometry::rotationDistance(T_W_C.linear(), anchors[j].T_W_C.linear()) * 180.0 / M_PI);
    report.pose_translation_rel =
        std::max(report.pose_translation_rel,
                 (T_W_C.translation() - anchors[j].T_W_C.translation()).norm() / median_depth);
  }
  std::ostringstream why;
  if (report.inliers < config_.min_inliers) {
    why << "too few inliers: " << report.inliers << " < " << config_.min_inliers;
  } else if (report.inlier_fraction < config_.min_inlier_fraction) {
    why << "inlier fraction " << report.inlier_fraction << " < " << config_.min_inlier_fraction;
  } else if (report.relative_residual > config_.max_relative_residual) {
    why << "relative residual " << report.relative_residual << " > "
        << config_.max_relative_residual;
  } else if (report.scale_jump > config_.max_scale_jump ||
             report.scale_jump < 1.0 / config_.max_scale_jump) {
    why << "scale jump " << report.scale_jump << " outside [1/" << config_.max_scale_jump << ", "
        << config_.max_scale_jump << "]";
  } else if (report.pose_rotation_deg > config_.max_pose_rotation_deg) {
    why << "shared-frame rotation disagreement " << report.pose_rotation_deg << " deg > "
        << config_.max_pose_rotation_deg;
  } else if (report.pose_translation_rel > config_.max_pose_translation_rel) {
    why << "shared-frame translation disagreement " << report.pose_translation_rel << " > "
        << config_.max_pose_translation_rel << " of the median depth";
  }
  report.reason = why.str();
  report.ok = report.reason.empty();
  return report;
}

}  // namespace carve::stream
