#include "carve_ros/core/stream/ground_truth_engine.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdlib>
#include <map>
#include <random>
#include <sstream>
#include <utility>

#include "carve_ros/core/common/error.h"
#include "carve_ros/core/engine/preprocess.h"
#include "carve_ros/core/geometry/rotation.h"
#include "carve_ros/core/geometry/unprojection.h"

namespace carve::stream {
namespace {

constexpr double kDegToRad = M_PI / 180.0;

// Crop-mode geometry of the reference preprocessing, without touching pixels.
engine::PreprocessInfo cropInfo(int width, int height, int target, int patch) {
  engine::PreprocessInfo info;
  info.original_width = width;
  info.original_height = height;
  info.resized_width = target;
  info.resized_height =
      engine::roundHalfEven(static_cast<double>(height) * target / width / patch) * patch;
  info.network_width = target;
  info.network_height = std::min(info.resized_height, target);
  info.offset_x = 0.0;
  info.offset_y = info.resized_height > target ? (info.resized_height - target) / 2 : 0;
  return info;
}

// A stable 64-bit mix (splitmix64) so the same seed and window give the same noise anywhere.
std::uint64_t mix(std::uint64_t x) {
  x += 0x9e3779b97f4a7c15ULL;
  x = (x ^ (x >> 30)) * 0xbf58476d1ce4e5b9ULL;
  x = (x ^ (x >> 27)) * 0x94d049bb133111ebULL;
  return x ^ (x >> 31);
}

Eigen::Vector3d gaussian3(std::mt19937_64& rng, double sigma) {
  std::normal_distribution<double> n(0.0, sigma);
  return Eigen::Vector3d(n(rng), n(rng), n(rng));
}

// Per-patch labels: 0 normal, 1 hole, 2 low confidence, 3 outlier (with its depth factor).
struct PatchLabels {
  int cols = 0;
  std::vector<int> label;
  std::vector<float> factor;
};

PatchLabels drawPatches(std::mt19937_64& rng, int width, int height, int patch,
                        const GroundTruthEngine::Corruption& c) {
  PatchLabels labels;
  labels.cols = (width + patch - 1) / patch;
  const int rows = (height + patch - 1) / patch;
  labels.label.assign(labels.cols * rows, 0);
  labels.factor.assign(labels.cols * rows, 1.0f);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  for (std::size_t k = 0; k < labels.label.size(); ++k) {
    const double r = u(rng);
    const double f = u(rng);
    if (r < c.holes_fraction) {
      labels.label[k] = 1;
    } else if (r < c.holes_fraction + c.low_conf_fraction) {
      labels.label[k] = 2;
      labels.factor[k] = static_cast<float>(0.7 + 0.6 * f);
    } else if (r < c.holes_fraction + c.low_conf_fraction + c.outlier_fraction) {
      labels.label[k] = 3;
      labels.factor[k] = static_cast<float>(std::exp(std::log(0.5) + f * std::log(4.0)));
    }
  }
  return labels;
}

double parseValue(const std::string& key, const std::string& text) {
  char* end = nullptr;
  const double value = std::strtod(text.c_str(), &end);
  if (text.empty() || *end != '\0' || !std::isfinite(value)) {
    throw Error("groundtruth corruption: " + key + " expects a number, got '" + text + "'");
  }
  return value;
}

// The fewest significant digits (at least the stream default, 6) that parse back to x.
std::string formatNumber(double x) {
  std::string text;
  for (int digits = 6; digits <= 17; ++digits) {
    std::ostringstream out;
    out.precision(digits);
    out << x;
    text = out.str();
    if (std::strtod(text.c_str(), nullptr) == x) break;
  }
  return text;
}

}  // namespace

bool GroundTruthEngine::Corruption::any() const {
  return depth_rel_noise > 0.0 || trans_noise_m > 0.0 || rot_noise_deg > 0.0 ||
         fov_rel_error > 0.0 || holes_fraction > 0.0 || low_conf_fraction > 0.0 ||
         outlier_fraction > 0.0 || drift_rot_deg > 0.0 || drift_scale_rel > 0.0;
}

std::string GroundTruthEngine::Corruption::validate() const {
  if (!(depth_rel_noise >= 0.0 && depth_rel_noise < 0.5)) return "depth must be in [0, 0.5)";
  if (!(trans_noise_m >= 0.0)) return "trans must be >= 0";
  if (!(rot_noise_deg >= 0.0)) return "rot must be >= 0";
  if (!(fov_rel_error >= 0.0 && fov_rel_error < 0.5)) return "fov must be in [0, 0.5)";
  if (!(holes_fraction >= 0.0 && low_conf_fraction >= 0.0 && outlier_fraction >= 0.0) ||
      holes_fraction + low_conf_fraction + outlier_fraction > 1.0) {
    return "holes + lowconf + outliers must be fractions summing to <= 1";
  }
  if (!(drift_rot_deg >= 0.0 && drift_rot_deg <= 90.0)) {
    return "drift_rot must be in [0, 90] degrees, got " + formatNumber(drift_rot_deg);
  }
  if (!(drift_scale_rel >= 0.0 && drift_scale_rel < 0.5)) {
    return "drift_scale must be in [0, 0.5), got " + formatNumber(drift_scale_rel);
  }
  return {};
}

GroundTruthEngine::Corruption GroundTruthEngine::Corruption::parse(
    const std::string& text, std::optional<bool>* random_sim3) {
  Corruption c;
  std::stringstream items(text);
  for (std::string item; std::getline(items, item, ',');) {
    if (item.empty()) continue;
    const auto eq = item.find('=');
    if (eq == std::string::npos) {
      throw Error("groundtruth corruption: expected key=value, got '" + item + "'");
    }
    const std::string key = item.substr(0, eq);
    const std::string value = item.substr(eq + 1);
    if (key == "depth") {
      c.depth_rel_noise = parseValue(key, value);
    } else if (key == "trans") {
      c.trans_noise_m = parseValue(key, value);
    } else if (key == "rot") {
      c.rot_noise_deg = parseValue(key, value);
    } else if (key == "fov") {
      c.fov_rel_error = parseValue(key, value);
    } else if (key == "holes") {
      c.holes_fraction = parseValue(key, value);
    } else if (key == "lowconf") {
      c.low_conf_fraction = parseValue(key, value);
    } else if (key == "outliers") {
      c.outlier_fraction = parseValue(key, value);
    } else if (key == "drift_rot") {
      c.drift_rot_deg = parseValue(key, value);
    } else if (key == "drift_scale") {
      c.drift_scale_rel = parseValue(key, value);
    } else if (key == "seed") {
      char* end = nullptr;
      c.seed = std::strtoull(value.c_str(), &end, 10);
      if (value.empty() || *end != '\0') {
        throw Error("groundtruth corruption: seed expects an integer, got '" + value + "'");
      }
    } else if (key == "sim3") {
      if (value != "0" && value != "1" && value != "on" && value != "off") {
        throw Error("groundtruth corruption: sim3 expects 0|1|on|off, got '" + value + "'");
      }
      if (random_sim3) *random_sim3 = value == "1" || value == "on";
    } else {
      throw Error("groundtruth corruption: unknown key '" + key +
                  "' (valid: depth, trans, rot, fov, holes, lowconf, outliers, drift_rot, "
                  "drift_scale, seed, sim3)");
    }
  }
  if (const auto error = c.validate(); !error.empty()) {
    throw Error("groundtruth corruption '" + text + "': " + error);
  }
  return c;
}

std::string GroundTruthEngine::Corruption::toString() const {
  std::ostringstream out;
  out << "depth=" << formatNumber(depth_rel_noise) << ",trans=" << formatNumber(trans_noise_m)
      << ",rot=" << formatNumber(rot_noise_deg) << ",fov=" << formatNumber(fov_rel_error)
      << ",holes=" << formatNumber(holes_fraction) << ",lowconf=" << formatNumber(low_conf_fraction)
      << ",outliers=" << formatNumber(outlier_fraction)
      << ",drift_rot=" << formatNumber(drift_rot_deg)
      << ",drift_scale=" << formatNumber(drift_scale_rel) << ",seed=" << seed;
  return out.str();
}

std::string GroundTruthEngine::Config::validate() const {
  if (const auto error = corruption.validate(); !error.empty()) return "corruption: " + error;
  if (!(sim3_min_scale > 0.0 && sim3_max_scale >= sim3_min_scale)) {
    return "sim3 scale range must satisfy 0 < min <= max";
  }
  if (!(sim3_max_rotation_deg >= 0.0) || !(sim3_max_translation >= 0.0)) {
    return "sim3 rotation and translation ranges must be >= 0";
  }
  if (patch_size_px <= 0 || target_width_px <= 0 || target_width_px % patch_size_px != 0) {
    return "target_width_px must be a positive multiple of patch_size_px";
  }
  if (!(confidence_hole >= 1.0f && confidence_low >= confidence_hole &&
        confidence_valid >= confidence_low)) {
    return "confidences must satisfy 1 <= hole <= low <= valid";
  }
  return {};
}

GroundTruthEngine::GroundTruthEngine(const Config& config) : config_(config) {
  if (const auto error = config_.validate(); !error.empty()) {
    throw Error("groundtruth engine: " + error);
  }
}

void GroundTruthEngine::checkCancel(const char* stage, std::size_t frame) const {
  if (cancelled_.load()) {
    throw Cancelled("groundtruth engine: window cancelled before " + std::string(stage) +
                    " of frame " + std::to_string(frame));
  }
}

namespace {

// The window-local metric frame L = the first camera: the true poses in it and the reported
// ones (corrupted; frame 0 stays exact).
struct LocalPoses {
  Eigen::Isometry3d T_L_W = Eigen::Isometry3d::Identity();
  std::vector<Eigen::Isometry3d> T_L_C;           // truth
  std::vector<Eigen::Isometry3d> T_L_C_reported;  // corrupted
};

// One frame at network resolution in its true camera.
struct NetworkDepth {
  engine::PreprocessInfo info;
  geometry::PinholeCamera camera_gt;  // the true camera in network pixels
  cv::Mat depth;                      // CV_32FC1 metres; 0 = unknown
  cv::Mat conf;                       // CV_32FC1
};

void requireGroundTruth(const std::vector<Frame>& frames) {
  if (frames.empty()) throw Error("groundtruth engine: empty window");
  for (const auto& f : frames) {
    const auto& gt = f.ground_truth;
    const std::string what =
        "groundtruth engine: frame " + std::to_string(f.index) + " (" + f.name + ")";
    if (gt.depth_m.empty() || !gt.T_W_C || !gt.camera || !gt.camera->valid()) {
      throw Error(what + " lacks ground truth (needs depth, pose and intrinsics; has" +
                  (gt.depth_m.empty() ? "" : " depth") + (gt.T_W_C ? " pose" : "") +
                  (gt.camera && gt.camera->valid() ? " intrinsics" : "") + ")");
    }
    if (gt.depth_m.type() != CV_32FC1) throw Error(what + ": depth_m must be CV_32FC1");
    if (f.rgb.empty()) throw Error(what + ": no image");
  }
}

// The window's random streams: from the seed, the window's first frame index and its size;
// stream 0 for the per-frame noise, the FoV and the Sim(3), stream 1 for the drift.
std::mt19937_64 windowRng(std::uint64_t seed, const std::vector<Frame>& frames, int stream) {
  const std::uint64_t window =
      mix(mix(seed) ^ mix(static_cast<std::uint64_t>(frames.front().index))) ^ frames.size();
  return std::mt19937_64(stream == 0 ? window : mix(window ^ mix(0xd1f7ULL + stream)));
}

// Per-frame pose noise in L: position noise of RMS norm trans, orientation noise of RMS angle
// rot (right-multiplied). Drawn for frame 0 too, which stays exact.
LocalPoses corruptPoses(const std::vector<Frame>& frames, const GroundTruthEngine::Corruption& c,
                        std::mt19937_64& rng) {
  const std::size_t n = frames.size();
  LocalPoses poses;
  poses.T_L_W = frames.front().ground_truth.T_W_C->inverse();
  poses.T_L_C.resize(n);
  poses.T_L_C_reported.resize(n);
  for (std::size_t i = 0; i < n; ++i) {
    poses.T_L_C[i] = poses.T_L_W * *frames[i].ground_truth.T_W_C;
    poses.T_L_C_reported[i] = poses.T_L_C[i];
    const Eigen::Vector3d dt = gaussian3(rng, c.trans_noise_m / std::sqrt(3.0));
    const Eigen::Vector3d dr = gaussian3(rng, c.rot_noise_deg * kDegToRad / std::sqrt(3.0));
    if (i == 0) continue;
    poses.T_L_C_reported[i].translation() += dt;
    poses.T_L_C_reported[i].linear() =
        poses.T_L_C[i].linear() * geometry::rotationFromAxisAngle(dr);
  }
  return poses;
}

// The window's drift: one rotation axis (unit, in L) and the translations' scale factor
// 1 +- drift_scale, both drawn from the drift stream whatever the keys say.
struct WindowDrift {
  Eigen::Vector3d axis = Eigen::Vector3d::UnitZ();
  double scale = 1.0;
};

WindowDrift drawDrift(const GroundTruthEngine::Corruption& c, std::mt19937_64& drift_rng) {
  WindowDrift drift;
  const Eigen::Vector3d axis = gaussian3(drift_rng, 1.0);
  if (axis.norm() >= 1e-9) drift.axis = axis.normalized();
  std::uniform_real_distribution<double> uniform(0.0, 1.0);
  drift.scale = 1.0 + (uniform(drift_rng) < 0.5 ? -1.0 : 1.0) * c.drift_scale_rel;
  return drift;
}

// Translations in L times the drift's scale, then frame k of n rotated about L's origin by
// k / (n - 1) * drift_rot about the drift's axis (frame 0 stays exact).
void applyDrift(const WindowDrift& drift, double drift_rot_deg, LocalPoses* poses) {
  const std::size_t n = poses->T_L_C_reported.size();
  if (n < 2 || (drift.scale == 1.0 && !(drift_rot_deg > 0.0))) return;
  for (std::size_t k = 1; k < n; ++k) {
    const double angle =
        static_cast<double>(k) / static_cast<double>(n - 1) * drift_rot_deg * kDegToRad;
    Eigen::Isometry3d R_drift = Eigen::Isometry3d::Identity();
    R_drift.linear() = geometry::rotationFromAxisAngle(drift.axis * angle);
    Eigen::Isometry3d& T = poses->T_L_C_reported[k];
    T.translation() *= drift.scale;
    T = R_drift * T;
  }
}

// Reported FoV / true FoV for the window: 1 +- fov, the sign drawn (nothing drawn when 0).
double drawFovFactor(const GroundTruthEngine::Corruption& c, std::mt19937_64& rng) {
  if (!(c.fov_rel_error > 0.0)) return 1.0;
  std::uniform_real_distribution<double> uniform(0.0, 1.0);
  return 1.0 + (uniform(rng) < 0.5 ? -1.0 : 1.0) * c.fov_rel_error;
}

// The ground-truth depth at network resolution (crop geometry, nearest sample), metric, with
// its confidence: valid where known, the hole floor where not.
NetworkDepth resampleDepth(const Frame& frame, const GroundTruthEngine::Config& config) {
  const auto& gt = frame.ground_truth;
  NetworkDepth out;
  out.info = cropInfo(frame.rgb.cols, frame.rgb.rows, config.target_width_px, config.patch_size_px);
  const engine::PreprocessInfo& info = out.info;
  const double sx = static_cast<double>(info.resized_width) / info.original_width;
  const double sy = static_cast<double>(info.resized_height) / info.original_height;
  const auto& cam = *gt.camera;
  // Intrinsics are given for the rgb image (cam.width may differ from rgb if unset/other).
  const double kx = cam.width > 0 ? static_cast<double>(info.original_width) / cam.width : 1.0;
  const double ky = cam.height > 0 ? static_cast<double>(info.original_height) / cam.height : 1.0;
  out.camera_gt = geometry::PinholeCamera{cam.fx * kx * sx,
                                          cam.fy * ky * sy,
                                          cam.cx * kx * sx - info.offset_x,
                                          cam.cy * ky * sy - info.offset_y,
                                          info.network_width,
                                          info.network_height};
  const int W = info.network_width, H = info.network_height;
  const double dx = static_cast<double>(gt.depth_m.cols) / info.original_width;
  const double dy = static_cast<double>(gt.depth_m.rows) / info.original_height;
  out.depth.create(H, W, CV_32FC1);
  out.conf.create(H, W, CV_32FC1);
  std::vector<int> xs(W);
  for (int u = 0; u < W; ++u) {
    xs[u] = std::clamp(static_cast<int>(std::lround((u + info.offset_x) / sx * dx)), 0,
                       gt.depth_m.cols - 1);
  }
  for (int v = 0; v < H; ++v) {
    const int y = std::clamp(static_cast<int>(std::lround((v + info.offset_y) / sy * dy)), 0,
                             gt.depth_m.rows - 1);
    const float* gt_row = gt.depth_m.ptr<float>(y);
    float* depth_row = out.depth.ptr<float>(v);
    float* conf_row = out.conf.ptr<float>(v);
    for (int u = 0; u < W; ++u) {
      const float d = gt_row[xs[u]];
      const bool known = d > 0.0f && std::isfinite(d);
      depth_row[u] = known ? d : 0.0f;
      conf_row[u] = known ? config.confidence_valid : config.confidence_hole;
    }
  }
  return out;
}

// Adds the distances of a frame's known points (clean depth, frame L) to L's origin: their
// mean is the window's normalisation, as VGGT normalises its training targets.
void accumulatePointDistances(const NetworkDepth& clean, const Eigen::Isometry3d& T_L_C,
                              double* sum, std::size_t* count) {
  for (int v = 0; v < clean.depth.rows; ++v) {
    const float* row = clean.depth.ptr<float>(v);
    for (int u = 0; u < clean.depth.cols; ++u) {
      const float d = row[u];
      if (!(d > 0.0f)) continue;
      *sum += (T_L_C * geometry::unprojectPixel(clean.camera_gt, u, v, d)).norm();
      ++*count;
    }
  }
}

// Per-pixel relative Gaussian depth noise, d * max(0.05, 1 + N(0, depth)); drawn for every
// pixel (known or not) when depth > 0, nothing drawn otherwise.
void addDepthNoise(const GroundTruthEngine::Corruption& c, std::mt19937_64& rng,
                   NetworkDepth* map) {
  if (!(c.depth_rel_noise > 0.0)) return;
  std::normal_distribution<float> noise(0.0f, static_cast<float>(c.depth_rel_noise));
  for (int v = 0; v < map->depth.rows; ++v) {
    float* row = map->depth.ptr<float>(v);
    for (int u = 0; u < map->depth.cols; ++u) {
      const float e = noise(rng);
      if (row[u] > 0.0f) row[u] *= std::max(0.05f, 1.0f + e);
    }
  }
}

// Holes (depth unknown, the confidence floor), low-confidence patches (extra depth error, low
// confidence) and outliers (gross depth error, normal confidence) on the known pixels.
void applyPatches(const PatchLabels& labels, const GroundTruthEngine::Config& config,
                  NetworkDepth* map) {
  const int patch = config.patch_size_px;
  for (int v = 0; v < map->depth.rows; ++v) {
    float* depth_row = map->depth.ptr<float>(v);
    float* conf_row = map->conf.ptr<float>(v);
    const int* label_row = labels.label.data() + (v / patch) * labels.cols;
    const float* factor_row = labels.factor.data() + (v / patch) * labels.cols;
    for (int u = 0; u < map->depth.cols; ++u) {
      if (!(depth_row[u] > 0.0f)) continue;
      const int k = u / patch;
      switch (label_row[k]) {
        case 1:
          depth_row[u] = 0.0f;
          conf_row[u] = config.confidence_hole;
          break;
        case 2:
          depth_row[u] *= factor_row[k];
          conf_row[u] = config.confidence_low;
          break;
        case 3:
          depth_row[u] *= factor_row[k];
          break;
        default:
          break;
      }
    }
  }
}

// The median of the window's known (corrupted) depths, 1 when there is none: what unknown
// depth reports (the network always answers; its confidence says how little that is worth).
float medianKnownDepth(const std::vector<NetworkDepth>& maps, std::vector<float>* buffer) {
  std::size_t pixels = 0;
  for (const auto& m : maps) pixels += m.depth.total();
  std::vector<float>& known = *buffer;
  known.resize(pixels);
  std::size_t n = 0;
  for (const auto& m : maps) {
    for (int v = 0; v < m.depth.rows; ++v) {
      const float* row = m.depth.ptr<float>(v);
      for (int u = 0; u < m.depth.cols; ++u) {
        if (row[u] > 0.0f) known[n++] = row[u];
      }
    }
  }
  if (n == 0) return 1.0f;
  std::nth_element(known.begin(), known.begin() + n / 2, known.begin() + n);
  return known[n / 2];
}

// The window's random Sim(3): log-uniform scale, uniform axis and angle, uniform translation
// per axis (identity, nothing drawn, when off).
geometry::Sim3 drawSim3(const GroundTruthEngine::Config& config, std::mt19937_64& rng) {
  geometry::Sim3 S;
  if (!config.randomSim3()) return S;
  std::uniform_real_distribution<double> uniform(0.0, 1.0);
  const double log_min = std::log(config.sim3_min_scale);
  const double log_max = std::log(config.sim3_max_scale);
  S.scale = std::exp(log_min + uniform(rng) * (log_max - log_min));
  Eigen::Vector3d axis = gaussian3(rng, 1.0);
  if (axis.norm() < 1e-9) axis = Eigen::Vector3d::UnitZ();
  const double angle = uniform(rng) * config.sim3_max_rotation_deg * kDegToRad;
  S.R = geometry::rotationFromAxisAngle(axis.normalized() * angle);
  for (int a = 0; a < 3; ++a) S.t[a] = (2.0 * uniform(rng) - 1.0) * config.sim3_max_translation;
  return S;
}

// The camera the network would decode: the true field of view times fov_factor, the principal
// point at the image centre.
geometry::PinholeCamera reportedCamera(const geometry::PinholeCamera& camera_gt,
                                       double fov_factor) {
  const int W = camera_gt.width, H = camera_gt.height;
  const double fov_x = 2.0 * std::atan(0.5 * W / camera_gt.fx) * fov_factor;
  const double fov_y = 2.0 * std::atan(0.5 * H / camera_gt.fy) * fov_factor;
  return geometry::PinholeCamera{
      0.5 * W / std::tan(0.5 * fov_x), 0.5 * H / std::tan(0.5 * fov_y), 0.5 * W, 0.5 * H, W, H};
}

// One frame as the network reports it: depth (unknown filled) scaled into the reported window
// frame, the reported camera and pose, and the point head = depth unprojected with them.
// Takes the map's buffers: its depth becomes the prediction's (filled and scaled in place), its
// confidence both confidences (nothing writes them).
engine::FramePrediction toPrediction(NetworkDepth&& map, const Eigen::Isometry3d& T_out_C,
                                     double fov_factor, float fill, float depth_scale) {
  engine::FramePrediction out;
  out.preprocess = map.info;
  const int W = map.info.network_width, H = map.info.network_height;
  out.camera = reportedCamera(map.camera_gt, fov_factor);
  out.T_C_W = geometry::cameraFromWorldFromPose(T_out_C);
  out.depth = map.depth;
  map.depth.release();
  for (int v = 0; v < H; ++v) {
    float* depth_row = out.depth.ptr<float>(v);
    for (int u = 0; u < W; ++u) {
      float& d = depth_row[u];
      d = (d > 0.0f ? d : fill) * depth_scale;
    }
  }
  out.world_points = geometry::unprojectDepth(out.depth, out.camera, T_out_C);
  out.depth_conf = map.conf;
  out.world_points_conf = map.conf;
  return out;
}

}  // namespace

// The draws of a window, in this order from one stream: pose noise (every frame), the FoV sign,
// per frame its patch labels then its depth noise (every pixel), the random Sim(3). The drift
// (axis, sign) comes from a second stream.
engine::WindowPrediction GroundTruthEngine::predict(const std::vector<Frame>& frames) {
  const auto start = std::chrono::steady_clock::now();
  checkCancel("depth resampling", 0);
  requireGroundTruth(frames);
  const Corruption& c = config_.corruption;
  const std::size_t n = frames.size();
  std::mt19937_64 rng = windowRng(c.seed, frames, 0);
  std::mt19937_64 drift_rng = windowRng(c.seed, frames, 1);

  LocalPoses poses = corruptPoses(frames, c, rng);
  const WindowDrift drift = drawDrift(c, drift_rng);
  applyDrift(drift, c.drift_rot_deg, &poses);
  const double fov_factor = drawFovFactor(c, rng);

  std::vector<NetworkDepth> maps(n);
  double distance_sum = 0.0;
  std::size_t distance_count = 0;
  for (std::size_t i = 0; i < n; ++i) {
    checkCancel("depth resampling", i);
    maps[i] = resampleDepth(frames[i], config_);
    accumulatePointDistances(maps[i], poses.T_L_C[i], &distance_sum, &distance_count);
    const PatchLabels labels = drawPatches(rng, maps[i].info.network_width,
                                           maps[i].info.network_height, config_.patch_size_px, c);
    addDepthNoise(c, rng, &maps[i]);
    applyPatches(labels, config_, &maps[i]);
  }
  if (distance_count == 0) throw Error("groundtruth engine: no valid depth in the window");
  const double norm_m = distance_sum / distance_count;
  const float fill = medianKnownDepth(maps, &known_depths_);

  geometry::Sim3 S_norm;
  S_norm.scale = 1.0 / norm_m;
  const geometry::Sim3 S_out_L = drawSim3(config_, rng) * S_norm;
  last_.normalisation_m = norm_m;
  last_.fov_factor = fov_factor;
  last_.drift_axis = drift.axis;
  last_.drift_scale = drift.scale;
  last_.S_out_W = S_out_L * geometry::Sim3::fromIsometry(poses.T_L_W);

  engine::WindowPrediction prediction;
  prediction.engine_name = "groundtruth";
  prediction.frames.resize(n);
  const float depth_scale = static_cast<float>(S_out_L.scale);
  for (std::size_t i = 0; i < n; ++i) {
    checkCancel("unprojection", i);
    prediction.frames[i] =
        toPrediction(std::move(maps[i]), S_out_L.applyToPose(poses.T_L_C_reported[i]), fov_factor,
                     fill, depth_scale);
  }
  prediction.inference_ms =
      std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count();
  return prediction;
}

}  // namespace carve::stream
