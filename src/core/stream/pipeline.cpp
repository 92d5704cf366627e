#include "carve_ros/core/stream/pipeline.h"

#include <algorithm>
#include <cassert>
#include <chrono>
#include <exception>
#include <set>
#include <sstream>

#include "carve_ros/core/common/enum_names.h"
#include "carve_ros/core/common/error.h"
#include "carve_ros/core/common/log.h"
#include "carve_ros/core/geometry/rotation.h"

namespace carve::stream {

namespace {

double msSince(std::chrono::steady_clock::time_point start) {
  return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start)
      .count();
}

// Checks the engine's output before anything trusts it; empty = fine.
std::string checkPrediction(const engine::WindowPrediction& prediction, const Window& window) {
  std::ostringstream why;
  if (prediction.frames.size() != window.frames.size()) {
    why << "engine returned " << prediction.frames.size() << " frames for a window of "
        << window.frames.size();
    return why.str();
  }
  const cv::Size size = prediction.frames.front().depth.size();
  for (std::size_t i = 0; i < prediction.frames.size(); ++i) {
    const engine::FramePrediction& f = prediction.frames[i];
    if (f.depth.type() != CV_32FC1 || f.depth.empty() || f.depth.size() != size ||
        f.depth_conf.type() != CV_32FC1 || f.depth_conf.size() != size) {
      why << "frame " << i << ": expected CV_32FC1 depth and confidence of " << size.width << "x"
          << size.height;
      return why.str();
    }
    if (!f.camera.valid() || !f.T_C_W.allFinite()) {
      why << "frame " << i << ": invalid camera or pose";
      return why.str();
    }
  }
  return {};
}

}  // namespace

const std::vector<std::pair<std::string, OverlapPolicy>>& overlapPolicyNames() {
  static const std::vector<std::pair<std::string, OverlapPolicy>> kNames = {
      {"first", OverlapPolicy::kFirst},
      {"latest", OverlapPolicy::kLatest},
      {"best_confidence", OverlapPolicy::kBestConfidence},
      {"fuse", OverlapPolicy::kFuse}};
  return kNames;
}

OverlapPolicy overlapPolicyFromName(const std::string& name) {
  return enumFromName(overlapPolicyNames(), name, "overlap policy");
}

std::string overlapPolicyName(OverlapPolicy policy) {
  return enumName(overlapPolicyNames(), policy);
}

std::string PipelineConfig::validate() const {
  std::string out;
  const auto add = [&out](const char* field, const std::string& err) {
    if (!err.empty()) out += std::string(field) + ": " + err;
  };
  add("buffer", buffer.validate());
  add("keyframes", keyframes.validate());
  add("windows", windows.validate());
  add("alignment", alignment.validate());
  add("output", output.validate());
  add("scale", scale.validate());
  add("intrinsics", intrinsics.validate());
  if (max_rejected_windows < 0) {
    out += "max_rejected_windows must be >= 0 (0 = never restart), got " +
           std::to_string(max_rejected_windows) + "; ";
  }
  return out;
}

namespace {
const PipelineConfig& validated(const PipelineConfig& config) {
  if (const std::string err = config.validate(); !err.empty()) {
    throw Error("PipelineConfig: " + err);
  }
  return config;
}
}  // namespace

Pipeline::Pipeline(const Config& config, WindowEngine& engine)
    : config_(validated(config)),
      engine_(engine),
      buffer_(config_.buffer),
      selector_(config_.keyframes),
      scheduler_(config_.windows),
      aligner_(config_.alignment),
      builder_(config_.output),
      scale_(config_.scale),
      trajectory_(config_.max_trajectory_length) {}

bool Pipeline::enqueue(Frame frame) {
  {
    std::lock_guard<std::mutex> lock(gate_mutex_);
    const KeyframeDecision decision = selector_.consider(frame.rgb);
    std::lock_guard<std::mutex> stats_lock(stats_mutex_);
    ++stats_.frames_in;
    stats_.last_disparity_px = decision.disparity_px;
    if (!decision.keyframe) return false;
    ++stats_.keyframes;
  }
  buffer_.push(std::move(frame));
  return true;
}

std::vector<WindowResult> Pipeline::process(std::size_t max_windows) {
  std::vector<WindowResult> results;
  while (results.size() < max_windows) {
    auto frame = buffer_.pop();
    if (!frame) break;
    if (auto window = scheduler_.push(std::move(*frame))) {
      results.push_back(runWindow(*window));
    }
  }
  return results;
}

std::vector<WindowResult> Pipeline::push(Frame frame) {
  enqueue(std::move(frame));
  return process();
}

std::vector<WindowResult> Pipeline::flush() {
  std::vector<WindowResult> results = process();
  if (auto window = scheduler_.flush()) results.push_back(runWindow(*window));
  if (!held_.empty()) {
    WindowResult* target = nullptr;
    WindowResult tail;
    if (!results.empty()) {
      target = &results.back();
    } else {
      tail.window_id = -1;  // no new window: only the held outputs
      tail.scale = scale_.estimate();
      target = &tail;
    }
    releaseHeld(true, target);
    if (target == &tail) results.push_back(std::move(tail));
  }
  return results;
}

void Pipeline::reset() {
  {
    std::lock_guard<std::mutex> lock(gate_mutex_);
    selector_.reset();
  }
  buffer_.clear();
  scheduler_.reset();
  scale_.reset();
  trajectory_.clear();
  anchors_.clear();
  held_.clear();
  previous_scale_.reset();
  newest_T_W_C_.reset();
  chain_started_ = false;
  segment_started_ = false;
  segment_reason_ = "reset";
  std::lock_guard<std::mutex> lock(stats_mutex_);
  ++stats_.segment;
  stats_.consecutive_rejected = 0;
}

PipelineStats Pipeline::stats() const {
  std::lock_guard<std::mutex> lock(stats_mutex_);
  PipelineStats s = stats_;
  s.frames_dropped = buffer_.dropped();
  return s;
}

WindowResult Pipeline::runWindow(const Window& window) {
  WindowResult result;
  result.window_id = window.id;
  result.keyframe_ids = window.keyframe_ids;
  result.num_shared = window.num_shared;
  result.is_flush = window.is_flush;
  result.engine_name = engine_.name();
  {
    std::lock_guard<std::mutex> lock(stats_mutex_);
    ++stats_.windows;
    result.segment = stats_.segment;
  }

  if (const std::string err = checkCalibration(window); !err.empty()) {
    reject(window, err, &result);  // before the engine: its work would be thrown away
    return result;
  }

  engine::WindowPrediction prediction;
  try {
    prediction = engine_.predict(window.frames);
  } catch (const Cancelled&) {
    // Abandoned on purpose (a reset or shutdown): no rejection, no recovery count; the window's
    // new frames are given up, the chain stays as it was.
    scheduler_.rollback(window);
    throw;
  } catch (const std::exception& e) {
    reject(window, std::string("engine failed: ") + e.what(), &result);
    return result;
  }
  result.inference_ms = prediction.inference_ms;
  if (!prediction.engine_name.empty()) result.engine_name = prediction.engine_name;
  if (const std::string err = checkPrediction(prediction, window); !err.empty()) {
    reject(window, "invalid prediction: " + err, &result);
    return result;
  }
  // Calibrated intrinsics: each calibrated frame's prediction re-expressed for its calibration
  // before anything (alignment, anchors, scale, outputs) reads its camera, depth or points.
  std::vector<std::optional<geometry::PinholeCamera>> estimated(window.frames.size());
  if (config_.intrinsics.mode != IntrinsicsMode::kEstimated) {
    for (std::size_t i = 0; i < window.frames.size(); ++i) {
      const auto& calibration = window.frames[i].calibration;
      if (!calibration || !calibration->valid()) continue;  // kAuto: the network's own
      try {
        estimated[i] =
            applyCalibration(prediction.frames[i], *calibration, config_.intrinsics.depth)
                .estimated;
      } catch (const Error& e) {
        reject(window, "intrinsics: frame " + window.frames[i].name + ": " + e.what(), &result);
        return result;
      }
    }
  }

  // Tie the window to the global frame: the first window defines it, a restarted chain is
  // placed at the old chain's newest pose, the others are aligned through their shared frames.
  const auto t_align = std::chrono::steady_clock::now();
  geometry::Sim3 S_W_L;
  const bool first = !chain_started_;
  if (first || window.num_shared == 0) {
    result.first_in_chain = first;
    result.alignment.ok = true;
    result.alignment.method = config_.alignment.method;
    if (!first) S_W_L = placeRestartedChain(prediction);
  } else {
    std::vector<AnchorFrame> anchors;
    std::vector<engine::FramePrediction> shared;
    for (int i = 0; i < window.num_shared; ++i) {
      // The scheduler shares the frames of the last accepted window (rollback keeps them,
      // restart drops them), and exactly those are the anchors.
      const auto it = anchors_.find(window.keyframe_ids[i]);
      assert(it != anchors_.end() && "a shared frame is not an anchor");
      if (it == anchors_.end()) {
        reject(window,
               "internal: shared keyframe " + std::to_string(window.keyframe_ids[i]) +
                   " has no anchor",
               &result);
        return result;
      }
      anchors.push_back(it->second);
      shared.push_back(prediction.frames[i]);
    }
    try {
      result.alignment = aligner_.align(anchors, shared, previous_scale_);
    } catch (const Error& e) {
      result.alignment.reason = e.what();
    }
    result.alignment_ms = msSince(t_align);
    if (!result.alignment.ok) {
      reject(window, "alignment: " + result.alignment.reason, &result);
      return result;
    }
    S_W_L = result.alignment.S_W_L;
  }
  result.alignment_ms = msSince(t_align);
  result.alignment.S_W_L = S_W_L;
  chain_started_ = true;
  previous_scale_ = S_W_L.scale;
  if (!segment_started_) {
    segment_started_ = true;
    result.new_segment = true;
    result.segment_reason = segment_reason_;
  }
  {
    std::lock_guard<std::mutex> lock(stats_mutex_);
    stats_.consecutive_rejected = 0;
  }

  // Global poses; the window's frames become the anchors for the next window.
  const auto t_out = std::chrono::steady_clock::now();
  std::vector<Candidate> candidates;
  // Only the frames the next window will share become anchors (global depth, pose, camera).
  const std::vector<std::int64_t> next_shared = scheduler_.nextSharedIds();
  anchors_.clear();
  for (std::size_t i = 0; i < window.frames.size(); ++i) {
    const engine::FramePrediction& p = prediction.frames[i];
    Candidate c;
    c.frame = window.frames[i];
    c.prediction = p;
    c.T_W_C = S_W_L.applyToPose(geometry::poseFromCameraFromWorld(p.T_C_W));
    c.depth_scale = S_W_L.scale;
    c.window_id = window.id;
    c.keyframe_id = window.keyframe_ids[i];
    double sum = 0.0;
    int n = 0;
    for (int v = 0; v < p.depth_conf.rows; v += 4) {
      const float* conf = p.depth_conf.ptr<float>(v);
      for (int u = 0; u < p.depth_conf.cols; u += 4) {
        sum += conf[u];
        ++n;
      }
    }
    c.mean_confidence = n > 0 ? sum / n : 0.0;
    c.camera_estimated = estimated[i];
    if (std::find(next_shared.begin(), next_shared.end(), c.keyframe_id) != next_shared.end()) {
      AnchorFrame a;
      a.keyframe_id = c.keyframe_id;
      a.T_W_C = c.T_W_C;
      a.depth = p.depth * S_W_L.scale;
      a.confidence = p.depth_conf;
      a.camera = p.camera;
      anchors_[a.keyframe_id] = a;
    }
    candidates.push_back(std::move(c));
  }
  newest_T_W_C_ = candidates.back().T_W_C;

  // Metric scale sees the window's new frames before its outputs are built.
  for (std::size_t i = first ? 0 : window.num_shared; i < candidates.size(); ++i) {
    const Candidate& c = candidates[i];
    scale_.observeDepth(c.prediction.depth, c.depth_scale, c.prediction.preprocess, c.frame);
    scale_.observePose(c.T_W_C, c.frame);
  }
  result.scale = scale_.estimate();

  for (std::size_t i = 0; i < candidates.size(); ++i) {
    Candidate& c = candidates[i];
    const bool shared = !first && static_cast<int>(i) < window.num_shared;
    if (config_.overlap_policy == OverlapPolicy::kFirst) {
      if (!shared) emit(c, &result);
      continue;
    }
    auto it = held_.find(c.keyframe_id);
    if (it == held_.end()) {
      held_.emplace(c.keyframe_id, std::move(c));
    } else if (config_.overlap_policy == OverlapPolicy::kFuse) {
      fuse(std::move(c), &it->second);
    } else if (config_.overlap_policy == OverlapPolicy::kLatest ||
               c.mean_confidence > it->second.mean_confidence) {
      it->second = std::move(c);
    }
  }
  if (config_.overlap_policy != OverlapPolicy::kFirst) releaseHeld(false, &result);
  std::sort(
      result.frames.begin(), result.frames.end(),
      [](const FrameOutput& a, const FrameOutput& b) { return a.keyframe_id < b.keyframe_id; });
  result.output_ms = msSince(t_out);
  return result;
}

std::string Pipeline::checkCalibration(const Window& window) const {
  if (config_.intrinsics.mode != IntrinsicsMode::kCalibrated) return {};
  for (const Frame& f : window.frames) {
    if (!f.calibration || !f.calibration->valid()) {
      return "intrinsics: calibrated but frame " + f.name +
             " has no calibration (no valid CameraInfo)";
    }
  }
  return {};
}

void Pipeline::reject(const Window& window, const std::string& reason, WindowResult* result) {
  result->rejected = true;
  result->reason = reason;
  result->scale = scale_.estimate();
  std::uint64_t in_a_row = 0;
  {
    std::lock_guard<std::mutex> lock(stats_mutex_);
    ++stats_.windows_rejected;
    in_a_row = ++stats_.consecutive_rejected;
  }
  CARVE_LOG(kWarn) << "window " << window.id << " rejected: " << reason;
  // Restart only while the next window would still share stale frames: after a restart (or
  // before any window was accepted) it shares none, and a rollback already starts afresh.
  const bool restart = config_.max_rejected_windows > 0 && window.num_shared > 0 &&
                       in_a_row >= static_cast<std::uint64_t>(config_.max_rejected_windows);
  if (!restart) {
    scheduler_.rollback(window);
    return;
  }
  scheduler_.restart(window);
  anchors_.clear();
  segment_started_ = false;
  segment_reason_ = "recovery after " + std::to_string(in_a_row) + " rejected windows: " + reason;
  int segment = 0;
  {
    std::lock_guard<std::mutex> lock(stats_mutex_);
    ++stats_.recoveries;
    segment = ++stats_.segment;
  }
  CARVE_LOG(kWarn) << "window " << window.id << ": " << in_a_row
                   << " windows rejected in a row; restarting the chain from the newest "
                   << "keyframes as segment " << segment
                   << " (placed at the last pose, same map frame)";
}

geometry::Sim3 Pipeline::placeRestartedChain(const engine::WindowPrediction& prediction) const {
  assert(newest_T_W_C_.has_value());
  const Eigen::Isometry3d T_L_C0 =
      geometry::poseFromCameraFromWorld(prediction.frames.front().T_C_W);
  const Eigen::Isometry3d T_W_C = newest_T_W_C_.value_or(Eigen::Isometry3d::Identity());
  geometry::Sim3 S_W_L;
  S_W_L.scale = previous_scale_.value_or(1.0);
  S_W_L.R = T_W_C.linear() * T_L_C0.linear().transpose();
  S_W_L.t = T_W_C.translation() - S_W_L.scale * (S_W_L.R * T_L_C0.translation());
  return S_W_L;
}

void Pipeline::fuse(Candidate&& newer, Candidate* held) {
  // Each window weighs the same: the newer one is 1 / (n + 1) of the mean of n + 1 poses.
  const int n = held->windows_fused;
  const double w = 1.0 / (n + 1);
  const Eigen::Quaterniond q_held(held->T_W_C.linear());
  const Eigen::Quaterniond q_newer(newer.T_W_C.linear());
  Eigen::Isometry3d T_W_C = Eigen::Isometry3d::Identity();
  T_W_C.linear() = q_held.slerp(w, q_newer).normalized().toRotationMatrix();
  T_W_C.translation() = (1.0 - w) * held->T_W_C.translation() + w * newer.T_W_C.translation();
  *held = std::move(newer);
  held->T_W_C = T_W_C;
  held->windows_fused = n + 1;
}

void Pipeline::releaseHeld(bool all, WindowResult* result) {
  const std::vector<std::int64_t> next = scheduler_.nextSharedIds();
  const std::set<std::int64_t> keep(next.begin(), next.end());
  for (auto it = held_.begin(); it != held_.end();) {
    if (!all && keep.count(it->first)) {
      ++it;
      continue;
    }
    emit(it->second, result);
    it = held_.erase(it);
  }
}

void Pipeline::emit(Candidate& c, WindowResult* result) {
  const ScaleEstimate scale = scale_.estimate();
  FrameOutput out =
      builder_.build(c.frame, c.prediction, c.T_W_C, c.depth_scale, scale, c.camera_estimated);
  out.keyframe_id = c.keyframe_id;
  out.window_id = c.window_id;
  out.source = c.frame;
  KeyframePose entry;
  entry.keyframe_id = c.keyframe_id;
  entry.stamp_ns = c.frame.stamp_ns;
  entry.index = c.frame.index;
  entry.window_id = c.window_id;
  entry.T_W_C = c.T_W_C;
  trajectory_.set(entry);
  {
    std::lock_guard<std::mutex> lock(stats_mutex_);
    ++stats_.frames_output;
  }
  result->frames.push_back(std::move(out));
}

}  // namespace carve::stream
