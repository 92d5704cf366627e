#include "carve_ros/core/stream/frame_output_builder.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <sstream>

#include <opencv2/imgproc.hpp>

#include "carve_ros/core/common/enum_names.h"
#include "carve_ros/core/common/error.h"
#include "carve_ros/core/geometry/rotation.h"
#include "carve_ros/core/geometry/unprojection.h"
#include "carve_ros/core/geometry/weighted_median.h"

namespace carve::stream {

namespace {

constexpr float kNaN = std::numeric_limits<float>::quiet_NaN();

// Resize factors of the preprocessing; identity when the prediction carries no info.
struct Mapping {
  double sx = 1.0, sy = 1.0, ox = 0.0, oy = 0.0;
  int orig_w = 0, orig_h = 0;
};

Mapping mappingOf(const engine::PreprocessInfo& pre, int net_w, int net_h) {
  Mapping m;
  m.orig_w = pre.original_width > 0 ? pre.original_width : net_w;
  m.orig_h = pre.original_height > 0 ? pre.original_height : net_h;
  if (pre.original_width > 0 && pre.resized_width > 0) {
    m.sx = static_cast<double>(pre.resized_width) / pre.original_width;
    m.sy = static_cast<double>(pre.resized_height) / pre.original_height;
    m.ox = pre.offset_x;
    m.oy = pre.offset_y;
  }
  return m;
}

}  // namespace

const std::vector<std::pair<std::string, DepthResolution>>& depthResolutionNames() {
  static const std::vector<std::pair<std::string, DepthResolution>> kNames = {
      {"network", DepthResolution::kNetwork}, {"original", DepthResolution::kOriginal}};
  return kNames;
}

DepthResolution depthResolutionFromName(const std::string& name) {
  return enumFromName(depthResolutionNames(), name, "depth resolution");
}

const std::vector<std::pair<std::string, ConfidenceThreshold>>& confidenceThresholdNames() {
  static const std::vector<std::pair<std::string, ConfidenceThreshold>> kNames = {
      {"absolute", ConfidenceThreshold::kAbsolute},
      {"percentile", ConfidenceThreshold::kPercentile}};
  return kNames;
}

ConfidenceThreshold confidenceThresholdFromName(const std::string& name) {
  return enumFromName(confidenceThresholdNames(), name, "confidence threshold mode");
}

std::string FrameOutputConfig::validate() const {
  std::ostringstream why;
  if (threshold_mode == ConfidenceThreshold::kPercentile &&
      !(confidence_threshold >= 0.0 && confidence_threshold < 100.0)) {
    why << "confidence_threshold must be a percentile in [0, 100), got " << confidence_threshold
        << "; ";
  }
  if (threshold_mode == ConfidenceThreshold::kAbsolute && !std::isfinite(confidence_threshold)) {
    why << "confidence_threshold must be finite, got " << confidence_threshold << "; ";
  }
  if (const std::string err = consistency.validate(); !err.empty()) why << "consistency." << err;
  return why.str();
}

geometry::PinholeCamera originalCamera(const geometry::PinholeCamera& network,
                                       const engine::PreprocessInfo& pre) {
  const Mapping m = mappingOf(pre, network.width, network.height);
  // Network u = x * sx - ox  <=>  x = (u + ox) / sx.
  return geometry::PinholeCamera{
      network.fx / m.sx,          network.fy / m.sy, (network.cx + m.ox) / m.sx,
      (network.cy + m.oy) / m.sy, m.orig_w,          m.orig_h};
}

const FrameOutputBuilder::RemapTable& FrameOutputBuilder::table(RemapTable& cache,
                                                                const std::array<double, 12>& key,
                                                                int width, int height,
                                                                bool to_network) const {
  if (!cache.map_x.empty() && cache.key == key) return cache;
  // key[0..3] = (sx, sy, ox, oy) of the mapping: to the source image x = (u + ox) / sx, to the
  // network u = x * sx - ox. key[4..5] = the source size.
  cache.key = key;
  cache.map_x.create(height, width, CV_32FC1);
  cache.map_y.create(height, width, CV_32FC1);
  for (int v = 0; v < height; ++v) {
    float* mx = cache.map_x.ptr<float>(v);
    float* my = cache.map_y.ptr<float>(v);
    for (int u = 0; u < width; ++u) {
      mx[u] = static_cast<float>(to_network ? (u + key[2]) / key[0] : u * key[0] - key[2]);
      my[u] = static_cast<float>(to_network ? (v + key[3]) / key[1] : v * key[1] - key[3]);
    }
  }
  // What cv::remap would derive from the float maps on every call, done once.
  cv::convertMaps(cache.map_x, cache.map_y, cache.fixed_xy, cache.fixed_a, CV_16SC2, false);
  const int src_w = static_cast<int>(key[4]);
  const int src_h = static_cast<int>(key[5]);
  const auto nearest = [](float x, int size) {
    const int i = cv::saturate_cast<short>(x);  // cv::remap's rounding of a float map
    return i >= 0 && i < size ? i : -1;
  };
  cache.col.resize(width);
  cache.row.resize(height);
  for (int u = 0; u < width; ++u) cache.col[u] = nearest(cache.map_x.ptr<float>(0)[u], src_w);
  for (int v = 0; v < height; ++v) cache.row[v] = nearest(cache.map_y.ptr<float>(v)[0], src_h);
  return cache;
}

cv::Mat FrameOutputBuilder::acquire(int rows, int cols, int type) const {
  // Room for the outputs of a few windows (a 16-frame window at 518x392 hands out ~30 MB);
  // beyond that, plain allocations.
  constexpr std::size_t kMaxPooledBytes = std::size_t{96} << 20;
  const auto bytes = [](const cv::Mat& m) { return m.total() * m.elemSize(); };
  const auto released = [](const cv::Mat& m) {
    return m.u != nullptr && CV_XADD(&m.u->refcount, 0) == 1;  // only the pool holds it
  };
  std::size_t pooled = 0;
  cv::Mat* spare = nullptr;
  for (cv::Mat& m : pool_) {
    if (released(m)) {
      if (m.rows == rows && m.cols == cols && m.type() == type) return m;
      spare = &m;
    }
    pooled += bytes(m);
  }
  cv::Mat fresh(rows, cols, type);
  if (pooled + bytes(fresh) <= kMaxPooledBytes) {
    pool_.push_back(fresh);
  } else if (spare && pooled - bytes(*spare) + bytes(fresh) <= kMaxPooledBytes) {
    *spare = fresh;  // a released image of another shape makes room
  }
  return fresh;
}

FrameOutputBuilder::FrameOutputBuilder(const Config& config) : config_(config) {
  if (const std::string err = config_.validate(); !err.empty()) {
    throw Error("FrameOutputConfig: " + err);
  }
}

namespace {

// Nearest-neighbour resampling through a separable table: out(v, u) = src(row[v], col[u]), the
// border value where either is -1. T is the pixel type; out is allocated, of the table's size.
template <typename T>
void sampleNearest(const cv::Mat& src, const std::vector<int>& col, const std::vector<int>& row,
                   T border, cv::Mat& out) {
  for (int v = 0; v < out.rows; ++v) {
    T* o = out.ptr<T>(v);
    if (row[v] < 0) {
      std::fill(o, o + out.cols, border);
      continue;
    }
    const T* s = src.ptr<T>(row[v]);
    for (int u = 0; u < out.cols; ++u) o[u] = col[u] >= 0 ? s[col[u]] : border;
  }
}

}  // namespace

FrameOutput FrameOutputBuilder::build(
    const Frame& frame, const engine::FramePrediction& p, const Eigen::Isometry3d& T_W_C,
    double depth_scale, const ScaleEstimate& scale,
    const std::optional<geometry::PinholeCamera>& camera_estimated) const {
  if (p.depth.type() != CV_32FC1 || p.depth_conf.type() != CV_32FC1 ||
      p.depth.size() != p.depth_conf.size()) {
    std::ostringstream why;
    why << "FrameOutputBuilder: frame " << frame.name
        << ": expected CV_32FC1 depth and confidence of one size, got types " << p.depth.type()
        << "/" << p.depth_conf.type();
    throw Error(why.str());
  }
  FrameOutput out;
  out.stamp_ns = frame.stamp_ns;
  out.index = frame.index;
  out.name = frame.name;
  out.scale = scale;
  out.T_W_C = T_W_C;
  out.T_W_C.translation() *= scale.scale;
  out.camera_network = p.camera;
  out.camera_original = originalCamera(p.camera, p.preprocess);
  out.calibrated = camera_estimated.has_value();
  out.camera_estimated = camera_estimated.value_or(p.camera);
  out.focal_error =
      out.calibrated && p.camera.fx > 0.0 ? out.camera_estimated.fx / p.camera.fx - 1.0 : 0.0;

  // Masks at network resolution. Pass 1: confidence statistics and the threshold.
  const cv::Mat& conf = p.depth_conf;
  // A quarter of the confidences (even u and v) is plenty for a percentile. Written by index
  // into a buffer sized for all of them: no call in the loop, the sums stay in registers.
  std::vector<double>& values = sample_;
  values.resize(static_cast<std::size_t>((conf.rows + 1) / 2) * ((conf.cols + 1) / 2));
  std::size_t n_values = 0;
  double conf_sum = 0.0;
  int n_valid = 0;
  for (int v = 0; v < conf.rows; ++v) {
    const float* d = p.depth.ptr<float>(v);
    const float* c = conf.ptr<float>(v);
    for (int u = 0; u < conf.cols; ++u) {
      if (!geometry::validDepth(d[u]) || !std::isfinite(c[u])) continue;
      conf_sum += c[u];
      ++n_valid;
      if (((u | v) & 1) == 0) values[n_values++] = c[u];
    }
  }
  values.resize(n_values);
  out.mean_confidence = n_valid > 0 ? conf_sum / n_valid : 0.0;
  out.confidence_threshold =
      config_.threshold_mode == ConfidenceThreshold::kAbsolute
          ? config_.confidence_threshold
          : (config_.confidence_threshold <= 0.0 || values.empty()
                 ? -std::numeric_limits<double>::infinity()
                 : geometry::percentileInPlace(values, config_.confidence_threshold));
  // Pass 2: consistency, mask and output depth together.
  const bool have_points =
      !p.world_points.empty() && p.world_points.size() == p.depth.size() && p.camera.valid();
  std::optional<geometry::DepthPointCheck> check;
  if (have_points) {
    check.emplace(p.camera, geometry::poseFromCameraFromWorld(p.T_C_W), config_.consistency);
    geometry::checkWorldPoints(p.depth, p.world_points);
  }
  const int rows = p.depth.rows, cols = p.depth.cols;
  cv::Mat consistency = acquire(rows, cols, CV_8UC1);
  cv::Mat mask = acquire(rows, cols, CV_8UC1);
  cv::Mat depth = acquire(rows, cols, CV_32FC1);
  const float thr = static_cast<float>(out.confidence_threshold);
  const float to_output = static_cast<float>(depth_scale * scale.scale);
  int n_consistent = 0;
  for (int v = 0; v < depth.rows; ++v) {
    const float* d = p.depth.ptr<float>(v);
    const float* c = conf.ptr<float>(v);
    const cv::Vec3f* b = have_points ? p.world_points.ptr<cv::Vec3f>(v) : nullptr;
    const float y = have_points ? check->rowFactor(v) : 0.0f;
    std::uint8_t* k = consistency.ptr<std::uint8_t>(v);
    std::uint8_t* m = mask.ptr<std::uint8_t>(v);
    float* o = depth.ptr<float>(v);
    for (int u = 0; u < depth.cols; ++u) {
      const bool agrees = !have_points || check->agrees(u, y, d[u], b[u]);
      k[u] = agrees ? 255 : 0;
      const bool valid = geometry::validDepth(d[u]);
      if (valid && agrees) ++n_consistent;
      const bool keep = valid && c[u] >= thr && (!config_.use_consistency || agrees);
      m[u] = keep ? 255 : 0;
      o[u] = valid && (keep || !config_.mask_depth) ? d[u] * to_output : kNaN;
    }
  }
  out.consistent_fraction = n_valid > 0 ? static_cast<double>(n_consistent) / n_valid : 1.0;

  if (config_.resolution == DepthResolution::kNetwork) {
    out.camera = out.camera_network;
    out.depth = depth;
    out.confidence = conf;  // shared with the prediction, which nothing mutates
    out.mask = mask;
    out.consistency = consistency;
    if (config_.keep_rgb && !frame.rgb.empty()) {
      // Sample the source image at the network pixels (undo crop/resize).
      const Mapping mp = mappingOf(p.preprocess, depth.cols, depth.rows);
      const double fx = static_cast<double>(frame.rgb.cols) / mp.orig_w;
      const double fy = static_cast<double>(frame.rgb.rows) / mp.orig_h;
      const std::array<double, 12> key = {mp.sx / fx,
                                          mp.sy / fy,
                                          mp.ox,
                                          mp.oy,
                                          static_cast<double>(frame.rgb.cols),
                                          static_cast<double>(frame.rgb.rows),
                                          static_cast<double>(depth.cols),
                                          static_cast<double>(depth.rows),
                                          1,
                                          0,
                                          0,
                                          0};
      const RemapTable& t = table(to_network_, key, depth.cols, depth.rows, true);
      out.rgb = acquire(depth.rows, depth.cols, frame.rgb.type());
      cv::remap(frame.rgb, out.rgb, t.fixed_xy, t.fixed_a, cv::INTER_LINEAR, cv::BORDER_CONSTANT,
                cv::Scalar(255, 255, 255));
    }
    return out;
  }

  // Original resolution: nearest-neighbour (no depth blending across edges), one separable
  // table for the four maps.
  out.camera = out.camera_original;
  const Mapping mp = mappingOf(p.preprocess, depth.cols, depth.rows);
  const std::array<double, 12> key = {mp.sx,
                                      mp.sy,
                                      mp.ox,
                                      mp.oy,
                                      static_cast<double>(depth.cols),
                                      static_cast<double>(depth.rows),
                                      static_cast<double>(mp.orig_w),
                                      static_cast<double>(mp.orig_h),
                                      0,
                                      0,
                                      0,
                                      0};
  const RemapTable& t = table(to_original_, key, mp.orig_w, mp.orig_h, false);
  out.depth = acquire(mp.orig_h, mp.orig_w, CV_32FC1);
  out.confidence = acquire(mp.orig_h, mp.orig_w, CV_32FC1);
  out.mask = acquire(mp.orig_h, mp.orig_w, CV_8UC1);
  out.consistency = acquire(mp.orig_h, mp.orig_w, CV_8UC1);
  sampleNearest<float>(depth, t.col, t.row, kNaN, out.depth);
  sampleNearest<float>(conf, t.col, t.row, 0.0f, out.confidence);
  sampleNearest<std::uint8_t>(mask, t.col, t.row, 0, out.mask);
  sampleNearest<std::uint8_t>(consistency, t.col, t.row, 0, out.consistency);
  if (config_.keep_rgb && !frame.rgb.empty()) {
    if (frame.rgb.cols == mp.orig_w && frame.rgb.rows == mp.orig_h) {
      out.rgb = frame.rgb;
    } else {
      out.rgb = acquire(mp.orig_h, mp.orig_w, frame.rgb.type());
      cv::resize(frame.rgb, out.rgb, cv::Size(mp.orig_w, mp.orig_h), 0, 0, cv::INTER_LINEAR);
    }
  }
  return out;
}

}  // namespace carve::stream
