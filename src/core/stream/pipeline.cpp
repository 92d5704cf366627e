#include "carve_ros/core/stream/pipeline.h"

#include <algorithm>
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
      {"best_confidence", OverlapPolicy::kBestConfidence}};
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
      scale_(config_.scale) {}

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

std::vector<WindowResult> Pipeline::process() {
  std::vector<WindowResult> results;
  while (auto frame = buffer_.pop()) {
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
  chain_started_ = false;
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
  }
  const auto reject = [&](const std::string& reason) {
    result.rejected = true;
    result.reason = reason;
    result.scale = scale_.estimate();
    {
      std::lock_guard<std::mutex> lock(stats_mutex_);
      ++stats_.windows_rejected;
    }
    scheduler_.rollback(window);
    CARVE_LOG(kWarn) << "window " << window.id << " rejected: " << reason;
  };

  engine::WindowPrediction prediction;
  try {
    prediction = engine_.predict(window.frames);
  } catch (const std::exception& e) {
    reject(std::string("engine failed: ") + e.what());
    return result;
  }
  result.inference_ms = prediction.inference_ms;
  if (!prediction.engine_name.empty()) result.engine_name = prediction.engine_name;
  if (const std::string err = checkPrediction(prediction, window); !err.empty()) {
    reject("invalid prediction: " + err);
    return result;
  }

  // Tie the window to the global frame.
  const auto t_align = std::chrono::steady_clock::now();
  geometry::Sim3 S_W_L;
  const bool first = !chain_started_ || window.num_shared == 0;
  if (first) {
    result.first_in_chain = true;
    result.alignment.ok = true;
    result.alignment.method = config_.alignment.method;
  } else {
    std::vector<AnchorFrame> anchors;
    std::vector<engine::FramePrediction> shared;
    for (int i = 0; i < window.num_shared; ++i) {
      const auto it = anchors_.find(window.keyframe_ids[i]);
      if (it == anchors_.end()) continue;  // cannot happen after rollback; be safe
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
      reject("alignment: " + result.alignment.reason);
      return result;
    }
    S_W_L = result.alignment.S_W_L;
  }
  result.alignment_ms = msSince(t_align);
  chain_started_ = true;
  previous_scale_ = S_W_L.scale;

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
  FrameOutput out = builder_.build(c.frame, c.prediction, c.T_W_C, c.depth_scale, scale);
  out.keyframe_id = c.keyframe_id;
  out.window_id = c.window_id;
  TrajectoryEntry entry;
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
