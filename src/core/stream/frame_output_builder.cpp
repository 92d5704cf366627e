#include "carve_ros/core/stream/frame_output_builder.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>
#include <sstream>

#include <opencv2/imgproc.hpp>

#if defined(__SSE2__)
#include <emmintrin.h>
#endif

#include "carve_ros/core/common/enum_names.h"
#include "carve_ros/core/common/error.h"
#include "carve_ros/core/geometry/order_statistics.h"
#include "carve_ros/core/geometry/rotation.h"
#include "carve_ros/core/geometry/unprojection.h"
#include "carve_ros/core/geometry/weighted_median.h"
#include "internal/separable_bilinear_remap.h"

namespace carve::stream {

namespace {

constexpr float kNaN = std::numeric_limits<float>::quiet_NaN();
constexpr float kInf = std::numeric_limits<float>::infinity();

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
  if (to_network) {
    cache.bilinear = std::make_shared<const internal::SeparableBilinearRemap>(
        cache.fixed_xy, cache.fixed_a, cv::Size(src_w, src_h));
  }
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
    if (v > 0 && row[v] == row[v - 1]) {  // upsampling repeats rows: copy the one just made
      std::memcpy(o, out.ptr<T>(v - 1), out.cols * sizeof(T));
      continue;
    }
    const T* s = src.ptr<T>(row[v]);
    for (int u = 0; u < out.cols; ++u) o[u] = col[u] >= 0 ? s[col[u]] : border;
  }
}

// The output pass over one frame at network resolution, a row at a time: consistency, mask and
// output depth per pixel, as the scalar rule in pixel() says, four pixels at a time where SSE2
// is there (bit for bit the same: see DepthPointCheck::agrees4), plus the confidence statistics.
class OutputPass {
 public:
  // check: null when there is no point head (then every pixel agrees).
  OutputPass(const geometry::DepthPointCheck* check, float threshold, float to_output,
             bool use_consistency, bool mask_depth)
      : check_(check),
        thr_(threshold),
        to_output_(to_output),
        use_consistency_(use_consistency),
        mask_depth_(mask_depth) {}

  // Row v of depth d, confidence c, points b (3 floats per pixel; null without a point head):
  // writes consistency k, mask m and output depth o.
  void row(int v, int cols, const float* d, const float* c, const float* b, std::uint8_t* k,
           std::uint8_t* m, float* o) {
    const float y = check_ ? check_->rowFactor(v) : 0.0f;
    int u = 0;
#if defined(CARVE_HAVE_AVX2_PATH)
    if (avx2_) u = rowAvx2(cols, y, d, c, b, k, m, o);
#endif
#if defined(__SSE2__)
    u = rowSse2(u, cols, y, d, c, b, k, m, o);
#endif
    for (; u < cols; ++u) pixel(u, y, d[u], c[u], b ? b + 3 * u : nullptr, k[u], m[u], o[u]);
  }

  // Pixels with valid depth and finite confidence (those the mean confidence is over).
  int n_valid() const {
    int n = n_valid_;
#if defined(__SSE2__)
    alignas(16) std::int32_t lanes[4];
    _mm_store_si128(reinterpret_cast<__m128i*>(lanes), valid_lanes_);
    n += lanes[0] + lanes[1] + lanes[2] + lanes[3];
#endif
    return n;
  }

  // The sum of those confidences in double, equal to summing them one by one in row-major
  // order: the lanes' sums are taken when no partial sum in any order can round (all values
  // positive multiples of 2^q, their sum below 2^(q + 52)), else the frame is summed again in
  // order. With confidences >= 1 that holds while their sum stays below 2^29 (a mean of ~2600
  // at 518x392).
  double confidenceSum(const cv::Mat& depth, const cv::Mat& conf) const {
    double sum = 0.0;
    float lowest = conf_min_;
#if defined(__SSE2__)
    alignas(16) double halves[4];
    _mm_store_pd(halves, sum_lo_);
    _mm_store_pd(halves + 2, sum_hi_);
    sum = (halves[0] + halves[1]) + (halves[2] + halves[3]);
    alignas(16) float mins[4];
    _mm_store_ps(mins, min_lanes_);
    lowest = std::min({lowest, mins[0], mins[1], mins[2], mins[3]});
#endif
    sum += sum_tail_;
    int exponent = 0;
    std::frexp(lowest, &exponent);
    if (lowest > 0.0f && sum < std::ldexp(1.0, exponent - 24 + 52)) return sum;
    double ordered = 0.0;
    for (int v = 0; v < conf.rows; ++v) {
      const float* d = depth.ptr<float>(v);
      const float* c = conf.ptr<float>(v);
      for (int u = 0; u < conf.cols; ++u) {
        if (geometry::validDepth(d[u]) && std::isfinite(c[u])) ordered += c[u];
      }
    }
    return ordered;
  }

  // Pixels with valid depth where both heads agree.
  int n_consistent() const { return n_consistent_; }

 private:
  void pixel(int u, float y, float d, float c, const float* b, std::uint8_t& k, std::uint8_t& m,
             float& o) {
    const bool agrees = !check_ || check_->agrees(u, y, d, cv::Vec3f(b[0], b[1], b[2]));
    k = agrees ? 255 : 0;
    const bool valid = geometry::validDepth(d);
    if (valid && agrees) ++n_consistent_;
    const bool keep = valid && c >= thr_ && (!use_consistency_ || agrees);
    m = keep ? 255 : 0;
    o = valid && (keep || !mask_depth_) ? d * to_output_ : kNaN;
    if (valid && std::isfinite(c)) {
      ++n_valid_;
      sum_tail_ += c;
      conf_min_ = std::min(conf_min_, c);
    }
  }

#if defined(CARVE_HAVE_AVX2_PATH)
  // rowSse2() eight pixels at a time, for CPUs with AVX2 (no FMA: the same roundings); returns
  // the first pixel left. Its counts and sums go to the scalar ones row by row (any order is
  // exact, see confidenceSum()).
  __attribute__((target("avx2"))) int rowAvx2(int cols, float y, const float* d, const float* c,
                                              const float* b, std::uint8_t* k, std::uint8_t* m,
                                              float* o) {
    const __m256 thr = _mm256_set1_ps(thr_), to_output = _mm256_set1_ps(to_output_);
    const __m256 nan = _mm256_set1_ps(kNaN), inf = _mm256_set1_ps(kInf);
    const __m256 abs_mask = _mm256_castsi256_ps(_mm256_set1_epi32(0x7fffffff));
    const __m256 all = _mm256_castsi256_ps(_mm256_set1_epi32(-1));
    __m256i consistent = _mm256_setzero_si256(), counted_n = _mm256_setzero_si256();
    __m256d sum_lo = _mm256_setzero_pd(), sum_hi = _mm256_setzero_pd();
    __m256 lowest = inf;
    int u = 0;
    for (; u + 8 <= cols; u += 8) {
      const __m256 dv = _mm256_loadu_ps(d + u), cv = _mm256_loadu_ps(c + u);
      const __m256 valid = _mm256_and_ps(_mm256_cmp_ps(dv, _mm256_setzero_ps(), _CMP_GT_OQ),
                                         _mm256_cmp_ps(dv, inf, _CMP_LT_OQ));
      const __m256 agrees = check_ ? check_->agrees8(u, y, dv, b + 3 * u) : all;
      __m256 keep = _mm256_and_ps(valid, _mm256_cmp_ps(cv, thr, _CMP_GE_OQ));
      if (use_consistency_) keep = _mm256_and_ps(keep, agrees);
      const __m256 write = mask_depth_ ? keep : valid;
      _mm256_storeu_ps(o + u, _mm256_or_ps(_mm256_and_ps(write, _mm256_mul_ps(dv, to_output)),
                                           _mm256_andnot_ps(write, nan)));
      const __m256i ag = _mm256_castps_si256(agrees), kp = _mm256_castps_si256(keep);
      const __m128i ag16 =
          _mm_packs_epi32(_mm256_castsi256_si128(ag), _mm256_extractf128_si256(ag, 1));
      const __m128i kp16 =
          _mm_packs_epi32(_mm256_castsi256_si128(kp), _mm256_extractf128_si256(kp, 1));
      _mm_storel_epi64(reinterpret_cast<__m128i*>(k + u), _mm_packs_epi16(ag16, ag16));
      _mm_storel_epi64(reinterpret_cast<__m128i*>(m + u), _mm_packs_epi16(kp16, kp16));
      consistent = _mm256_sub_epi32(consistent, _mm256_castps_si256(_mm256_and_ps(valid, agrees)));
      const __m256 counted =
          _mm256_and_ps(valid, _mm256_cmp_ps(_mm256_and_ps(cv, abs_mask), inf, _CMP_LT_OQ));
      counted_n = _mm256_sub_epi32(counted_n, _mm256_castps_si256(counted));
      const __m256 summed = _mm256_and_ps(counted, cv);  // +0 elsewhere: adds nothing
      sum_lo = _mm256_add_pd(sum_lo, _mm256_cvtps_pd(_mm256_castps256_ps128(summed)));
      sum_hi = _mm256_add_pd(sum_hi, _mm256_cvtps_pd(_mm256_extractf128_ps(summed, 1)));
      lowest = _mm256_min_ps(lowest, _mm256_or_ps(summed, _mm256_andnot_ps(counted, inf)));
    }
    alignas(32) std::int32_t ints[8];
    alignas(32) double sums[4];
    alignas(32) float mins[8];
    _mm256_store_si256(reinterpret_cast<__m256i*>(ints), consistent);
    for (const std::int32_t i : ints) n_consistent_ += i;
    _mm256_store_si256(reinterpret_cast<__m256i*>(ints), counted_n);
    for (const std::int32_t i : ints) n_valid_ += i;
    _mm256_store_pd(sums, _mm256_add_pd(sum_lo, sum_hi));
    for (const double x : sums) sum_tail_ += x;
    _mm256_store_ps(mins, lowest);
    for (const float x : mins) conf_min_ = std::min(conf_min_, x);
    return u;
  }
#endif

#if defined(__SSE2__)
  // Four pixels at a time from pixel u; returns the first pixel left for pixel().
  int rowSse2(int u, int cols, float y, const float* d, const float* c, const float* b,
              std::uint8_t* k, std::uint8_t* m, float* o) {
    const __m128 thr = _mm_set1_ps(thr_), to_output = _mm_set1_ps(to_output_);
    const __m128 nan = _mm_set1_ps(kNaN), inf = _mm_set1_ps(kInf);
    const __m128 abs_mask = _mm_castsi128_ps(_mm_set1_epi32(0x7fffffff));
    const __m128 all = _mm_castsi128_ps(_mm_set1_epi32(-1));
    for (; u + 4 <= cols; u += 4) {
      const __m128 dv = _mm_loadu_ps(d + u), cv = _mm_loadu_ps(c + u);
      const __m128 valid = geometry::DepthPointCheck::validDepth4(dv);
      const __m128 agrees = check_ ? check_->agrees4(u, y, dv, b + 3 * u) : all;
      __m128 keep = _mm_and_ps(valid, _mm_cmpge_ps(cv, thr));
      if (use_consistency_) keep = _mm_and_ps(keep, agrees);
      const __m128 write = mask_depth_ ? keep : valid;
      _mm_storeu_ps(o + u, _mm_or_ps(_mm_and_ps(write, _mm_mul_ps(dv, to_output)),
                                     _mm_andnot_ps(write, nan)));
      storeBytes(agrees, k + u);
      storeBytes(keep, m + u);
      consistent_lanes_ =
          _mm_sub_epi32(consistent_lanes_, _mm_castps_si128(_mm_and_ps(valid, agrees)));
      const __m128 counted = _mm_and_ps(valid, _mm_cmplt_ps(_mm_and_ps(cv, abs_mask), inf));
      valid_lanes_ = _mm_sub_epi32(valid_lanes_, _mm_castps_si128(counted));
      const __m128 summed = _mm_and_ps(counted, cv);  // +0 elsewhere: adds nothing
      sum_lo_ = _mm_add_pd(sum_lo_, _mm_cvtps_pd(summed));
      sum_hi_ = _mm_add_pd(sum_hi_, _mm_cvtps_pd(_mm_movehl_ps(summed, summed)));
      min_lanes_ = _mm_min_ps(min_lanes_, _mm_or_ps(summed, _mm_andnot_ps(counted, inf)));
    }
    alignas(16) std::int32_t lanes[4];
    _mm_store_si128(reinterpret_cast<__m128i*>(lanes), consistent_lanes_);
    n_consistent_ += lanes[0] + lanes[1] + lanes[2] + lanes[3];
    consistent_lanes_ = _mm_setzero_si128();
    return u;
  }
  // Four all-ones / zero lanes as four 255 / 0 bytes.
  static void storeBytes(__m128 lanes, std::uint8_t* out) {
    const __m128i words = _mm_packs_epi32(_mm_castps_si128(lanes), _mm_setzero_si128());
    const std::int32_t bytes = _mm_cvtsi128_si32(_mm_packs_epi16(words, _mm_setzero_si128()));
    std::memcpy(out, &bytes, sizeof(bytes));
  }

  __m128i consistent_lanes_ = _mm_setzero_si128();
  __m128i valid_lanes_ = _mm_setzero_si128();
  __m128d sum_lo_ = _mm_setzero_pd(), sum_hi_ = _mm_setzero_pd();
  __m128 min_lanes_ = _mm_set1_ps(kInf);
#endif

#if defined(CARVE_HAVE_AVX2_PATH)
  const bool avx2_ = __builtin_cpu_supports("avx2");
#endif
  const geometry::DepthPointCheck* check_;
  const float thr_, to_output_;
  const bool use_consistency_, mask_depth_;
  int n_valid_ = 0, n_consistent_ = 0;
  double sum_tail_ = 0.0;
  float conf_min_ = kInf;
};

// The p-th percentile of the sample, as geometry::percentileInPlace gives it for the same values
// in double (floats order as their doubles do, so the same two neighbours are interpolated).
// lo and hi: the sample's least and greatest value.
double samplePercentile(double p, float lo, float hi, FrameOutputSample* sample) {
  const std::vector<float>& values = sample->values;
  p = std::clamp(p, 0.0, 100.0);
  const double pos = p / 100.0 * static_cast<double>(values.size() - 1);
  const std::size_t k = static_cast<std::size_t>(std::floor(pos));
  float low = 0.0f, high = 0.0f;
  if (!geometry::selectPair(values.data(), values.size(), k, lo, hi, &sample->select, &low,
                            &high)) {
    std::vector<double> copy(values.begin(), values.end());
    return geometry::percentileInPlace(copy, p);
  }
  if (k + 1 >= values.size()) return low;
  const double f = pos - static_cast<double>(k);
  return static_cast<double>(low) * (1.0 - f) + static_cast<double>(high) * f;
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

  // Masks at network resolution. The threshold first: a percentile of a quarter of the
  // confidences (even u and v) is plenty, so only the even rows are read here.
  const cv::Mat& conf = p.depth_conf;
  if (config_.threshold_mode == ConfidenceThreshold::kAbsolute) {
    out.confidence_threshold = config_.confidence_threshold;
  } else if (config_.confidence_threshold <= 0.0) {
    out.confidence_threshold = -std::numeric_limits<double>::infinity();
  } else {
    std::vector<float>& values = sample_.values;
    values.resize(static_cast<std::size_t>((conf.rows + 1) / 2) * ((conf.cols + 1) / 2));
    std::size_t n_values = 0;
    float lo = kInf, hi = -kInf;
    for (int v = 0; v < conf.rows; v += 2) {
      const float* d = p.depth.ptr<float>(v);
      const float* c = conf.ptr<float>(v);
      for (int u = 0; u < conf.cols; u += 2) {
        // Written always, kept when counted: no branch to mispredict.
        const bool take = geometry::validDepth(d[u]) && std::isfinite(c[u]);
        values[n_values] = c[u];
        n_values += take ? 1 : 0;
        lo = std::min(lo, take ? c[u] : kInf);
        hi = std::max(hi, take ? c[u] : -kInf);
      }
    }
    values.resize(n_values);
    out.confidence_threshold =
        values.empty() ? -std::numeric_limits<double>::infinity()
                       : samplePercentile(config_.confidence_threshold, lo, hi, &sample_);
  }
  // Then one pass: consistency, mask, output depth and the confidence statistics together.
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
  OutputPass pass(check ? &*check : nullptr, static_cast<float>(out.confidence_threshold),
                  static_cast<float>(depth_scale * scale.scale), config_.use_consistency,
                  config_.mask_depth);
  for (int v = 0; v < rows; ++v) {
    pass.row(v, cols, p.depth.ptr<float>(v), conf.ptr<float>(v),
             have_points ? p.world_points.ptr<float>(v) : nullptr, consistency.ptr<std::uint8_t>(v),
             mask.ptr<std::uint8_t>(v), depth.ptr<float>(v));
  }
  const int n_valid = pass.n_valid();
  const int n_consistent = pass.n_consistent();
  out.mean_confidence = n_valid > 0 ? pass.confidenceSum(p.depth, conf) / n_valid : 0.0;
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
      if (frame.rgb.type() == CV_8UC3 && t.bilinear->valid()) {
        t.bilinear->apply(frame.rgb, out.rgb, cv::Vec3b(255, 255, 255));  // = the remap below
      } else {
        cv::remap(frame.rgb, out.rgb, t.fixed_xy, t.fixed_a, cv::INTER_LINEAR, cv::BORDER_CONSTANT,
                  cv::Scalar(255, 255, 255));
      }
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
