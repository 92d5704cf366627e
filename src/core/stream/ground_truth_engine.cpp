#include "carve_ros/core/stream/ground_truth_engine.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdlib>
#include <map>
#include <random>
#include <sstream>

#include "carve_ros/core/common/error.h"
#include "carve_ros/core/engine/preprocess.h"
#include "carve_ros/core/geometry/rotation.h"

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

}  // namespace

bool GroundTruthEngine::Corruption::any() const {
  return depth_rel_noise > 0.0 || trans_noise_m > 0.0 || rot_noise_deg > 0.0 ||
         fov_rel_error > 0.0 || holes_fraction > 0.0 || low_conf_fraction > 0.0 ||
         outlier_fraction > 0.0;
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
                  "' (valid: depth, trans, rot, fov, holes, lowconf, outliers, seed, sim3)");
    }
  }
  if (const auto error = c.validate(); !error.empty()) {
    throw Error("groundtruth corruption '" + text + "': " + error);
  }
  return c;
}

std::string GroundTruthEngine::Corruption::toString() const {
  std::ostringstream out;
  out << "depth=" << depth_rel_noise << ",trans=" << trans_noise_m << ",rot=" << rot_noise_deg
      << ",fov=" << fov_rel_error << ",holes=" << holes_fraction << ",lowconf=" << low_conf_fraction
      << ",outliers=" << outlier_fraction << ",seed=" << seed;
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

engine::WindowPrediction GroundTruthEngine::predict(const std::vector<Frame>& frames) {
  const auto start = std::chrono::steady_clock::now();
  checkCancel("depth resampling", 0);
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
  const Corruption& c = config_.corruption;
  std::mt19937_64 rng(mix(mix(c.seed) ^ mix(static_cast<std::uint64_t>(frames.front().index))) ^
                      frames.size());
  std::uniform_real_distribution<double> uniform(0.0, 1.0);
  const std::size_t n = frames.size();

  // Window-local metric frame L = the first camera; corrupted poses (frame 0 stays exact).
  const Eigen::Isometry3d T_L_W = frames.front().ground_truth.T_W_C->inverse();
  std::vector<Eigen::Isometry3d> T_L_C(n), T_L_C_noisy(n);
  for (std::size_t i = 0; i < n; ++i) {
    T_L_C[i] = T_L_W * *frames[i].ground_truth.T_W_C;
    T_L_C_noisy[i] = T_L_C[i];
    const Eigen::Vector3d dt = gaussian3(rng, c.trans_noise_m / std::sqrt(3.0));
    const Eigen::Vector3d dr = gaussian3(rng, c.rot_noise_deg * kDegToRad / std::sqrt(3.0));
    if (i == 0) continue;
    T_L_C_noisy[i].translation() += dt;
    T_L_C_noisy[i].linear() = T_L_C[i].linear() * geometry::rotationFromAxisAngle(dr);
  }
  const double fov_factor =
      c.fov_rel_error > 0.0 ? 1.0 + (uniform(rng) < 0.5 ? -1.0 : 1.0) * c.fov_rel_error : 1.0;

  // Depth at network resolution (metric, ground-truth camera), then noise and patches.
  struct Work {
    engine::PreprocessInfo info;
    geometry::PinholeCamera camera_gt;  // network pixels
    cv::Mat depth;                      // metric, corrupted; 0 = unknown
    cv::Mat conf;
  };
  std::vector<Work> work(n);
  double sum_norm = 0.0;
  std::size_t count = 0;
  std::vector<float> valid_depths;
  const int patch = config_.patch_size_px;
  for (std::size_t i = 0; i < n; ++i) {
    checkCancel("depth resampling", i);
    const auto& gt = frames[i].ground_truth;
    Work& w = work[i];
    w.info = cropInfo(frames[i].rgb.cols, frames[i].rgb.rows, config_.target_width_px, patch);
    const double sx = static_cast<double>(w.info.resized_width) / w.info.original_width;
    const double sy = static_cast<double>(w.info.resized_height) / w.info.original_height;
    const auto& cam = *gt.camera;
    // Intrinsics are given for the rgb image (cam.width may differ from rgb if unset/other).
    const double kx = cam.width > 0 ? static_cast<double>(w.info.original_width) / cam.width : 1.0;
    const double ky =
        cam.height > 0 ? static_cast<double>(w.info.original_height) / cam.height : 1.0;
    w.camera_gt = geometry::PinholeCamera{cam.fx * kx * sx,
                                          cam.fy * ky * sy,
                                          cam.cx * kx * sx - w.info.offset_x,
                                          cam.cy * ky * sy - w.info.offset_y,
                                          w.info.network_width,
                                          w.info.network_height};
    const int W = w.info.network_width, H = w.info.network_height;
    const double dx = static_cast<double>(gt.depth_m.cols) / w.info.original_width;
    const double dy = static_cast<double>(gt.depth_m.rows) / w.info.original_height;
    const PatchLabels labels = drawPatches(rng, W, H, patch, c);
    std::normal_distribution<float> noise(0.0f, static_cast<float>(c.depth_rel_noise));
    w.depth.create(H, W, CV_32FC1);
    w.conf.create(H, W, CV_32FC1);
    const Eigen::Matrix3d R = T_L_C[i].linear();
    const Eigen::Vector3d t = T_L_C[i].translation();
    std::vector<int> xs(W);
    for (int u = 0; u < W; ++u) {
      xs[u] = std::clamp(static_cast<int>(std::lround((u + w.info.offset_x) / sx * dx)), 0,
                         gt.depth_m.cols - 1);
    }
    const bool noisy = c.depth_rel_noise > 0.0;
    for (int v = 0; v < H; ++v) {
      const int y = std::clamp(static_cast<int>(std::lround((v + w.info.offset_y) / sy * dy)), 0,
                               gt.depth_m.rows - 1);
      const float* gt_row = gt.depth_m.ptr<float>(y);
      float* depth_row = w.depth.ptr<float>(v);
      float* conf_row = w.conf.ptr<float>(v);
      const int* label_row = labels.label.data() + (v / patch) * labels.cols;
      const float* factor_row = labels.factor.data() + (v / patch) * labels.cols;
      const double ry = (v - w.camera_gt.cy) / w.camera_gt.fy;
      for (int u = 0; u < W; ++u) {
        const float d = gt_row[xs[u]];
        const float e = noisy ? noise(rng) : 0.0f;
        float& out = depth_row[u];
        float& conf = conf_row[u];
        if (!(d > 0.0f) || !std::isfinite(d)) {
          out = 0.0f;
          conf = config_.confidence_hole;
          continue;
        }
        // Normalisation from the clean ground truth, as VGGT normalises its training targets.
        const Eigen::Vector3d p_C(d * (u - w.camera_gt.cx) / w.camera_gt.fx, d * ry, d);
        sum_norm += (R * p_C + t).norm();
        ++count;
        out = d * std::max(0.05f, 1.0f + e);
        conf = config_.confidence_valid;
        const int k = u / patch;
        switch (label_row[k]) {
          case 1:
            out = 0.0f;
            conf = config_.confidence_hole;
            break;
          case 2:
            out *= factor_row[k];
            conf = config_.confidence_low;
            break;
          case 3:
            out *= factor_row[k];
            break;
          default:
            break;
        }
        if (out > 0.0f) valid_depths.push_back(out);
      }
    }
  }
  if (count == 0) throw Error("groundtruth engine: no valid depth in the window");
  const double norm_m = sum_norm / count;
  // Unknown depth gets the window's median (the network always answers; its confidence says
  // how little that answer is worth).
  float fill = 1.0f;
  if (!valid_depths.empty()) {
    std::nth_element(valid_depths.begin(), valid_depths.begin() + valid_depths.size() / 2,
                     valid_depths.end());
    fill = valid_depths[valid_depths.size() / 2];
  }

  // The random Sim(3) of this window (identity when off).
  geometry::Sim3 S_rand;
  if (config_.randomSim3()) {
    const double log_min = std::log(config_.sim3_min_scale);
    const double log_max = std::log(config_.sim3_max_scale);
    S_rand.scale = std::exp(log_min + uniform(rng) * (log_max - log_min));
    Eigen::Vector3d axis = gaussian3(rng, 1.0);
    if (axis.norm() < 1e-9) axis = Eigen::Vector3d::UnitZ();
    const double angle = uniform(rng) * config_.sim3_max_rotation_deg * kDegToRad;
    S_rand.R = geometry::rotationFromAxisAngle(axis.normalized() * angle);
    for (int a = 0; a < 3; ++a) {
      S_rand.t[a] = (2.0 * uniform(rng) - 1.0) * config_.sim3_max_translation;
    }
  }
  geometry::Sim3 S_norm;
  S_norm.scale = 1.0 / norm_m;
  const geometry::Sim3 S_out_L = S_rand * S_norm;
  last_.normalisation_m = norm_m;
  last_.fov_factor = fov_factor;
  last_.S_out_W = S_out_L * geometry::Sim3::fromIsometry(T_L_W);

  engine::WindowPrediction prediction;
  prediction.engine_name = "groundtruth";
  prediction.frames.resize(n);
  for (std::size_t i = 0; i < n; ++i) {
    checkCancel("unprojection", i);
    Work& w = work[i];
    engine::FramePrediction& out = prediction.frames[i];
    out.preprocess = w.info;
    const int W = w.info.network_width, H = w.info.network_height;
    const double fov_x = 2.0 * std::atan(0.5 * W / w.camera_gt.fx) * fov_factor;
    const double fov_y = 2.0 * std::atan(0.5 * H / w.camera_gt.fy) * fov_factor;
    out.camera = geometry::PinholeCamera{
        0.5 * W / std::tan(0.5 * fov_x), 0.5 * H / std::tan(0.5 * fov_y), 0.5 * W, 0.5 * H, W, H};
    const Eigen::Isometry3d T_out_C = S_out_L.applyToPose(T_L_C_noisy[i]);
    out.T_C_W = geometry::cameraFromWorldFromPose(T_out_C);
    const float depth_scale = static_cast<float>(S_out_L.scale);
    out.depth = w.depth.clone();
    out.world_points.create(H, W, CV_32FC3);
    const Eigen::Matrix3d R = T_out_C.linear();
    const Eigen::Vector3d t = T_out_C.translation();
    for (int v = 0; v < H; ++v) {
      float* depth_row = out.depth.ptr<float>(v);
      cv::Vec3f* point_row = out.world_points.ptr<cv::Vec3f>(v);
      const double ry = (v - out.camera.cy) / out.camera.fy;
      for (int u = 0; u < W; ++u) {
        float& d = depth_row[u];
        d = (d > 0.0f ? d : fill) * depth_scale;
        const Eigen::Vector3d p_C(d * (u - out.camera.cx) / out.camera.fx, d * ry, d);
        const Eigen::Vector3d p = R * p_C + t;
        point_row[u] = cv::Vec3f(static_cast<float>(p.x()), static_cast<float>(p.y()),
                                 static_cast<float>(p.z()));
      }
    }
    out.depth_conf = w.conf;
    out.world_points_conf = w.conf.clone();
  }
  prediction.inference_ms =
      std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count();
  return prediction;
}

}  // namespace carve::stream
