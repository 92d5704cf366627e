#pragma once

#include <cstdint>
#include <map>
#include <mutex>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "carve_ros/core/common/frame.h"
#include "carve_ros/core/stream/frame_buffer.h"
#include "carve_ros/core/stream/frame_output.h"
#include "carve_ros/core/stream/frame_output_builder.h"
#include "carve_ros/core/stream/keyframe_selector.h"
#include "carve_ros/core/stream/metric_scale.h"
#include "carve_ros/core/stream/trajectory.h"
#include "carve_ros/core/stream/window_aligner.h"
#include "carve_ros/core/stream/window_engine.h"
#include "carve_ros/core/stream/window_scheduler.h"

namespace carve::stream {

// Which window's output a frame seen by two windows keeps. kFirst emits at once; the others
// hold a window's last K frames until the next window has seen them (latency of one window).
enum class OverlapPolicy { kFirst, kLatest, kBestConfidence };
// {"first", "latest", "best_confidence"}.
const std::vector<std::pair<std::string, OverlapPolicy>>& overlapPolicyNames();
OverlapPolicy overlapPolicyFromName(const std::string& name);
std::string overlapPolicyName(OverlapPolicy policy);

struct PipelineConfig {
  FrameBufferConfig buffer;
  KeyframeSelectorConfig keyframes;
  WindowSchedulerConfig windows;
  WindowAlignerConfig alignment;
  FrameOutputConfig output;
  MetricScaleConfig scale;
  OverlapPolicy overlap_policy = OverlapPolicy::kFirst;

  std::string validate() const;  // all nested configs, prefixed with their field name
};

// What one window produced.
struct WindowResult {
  int window_id = 0;  // -1: flush() released held outputs without running a new window
  std::vector<std::int64_t> keyframe_ids;
  int num_shared = 0;
  bool is_flush = false;
  bool first_in_chain = false;  // defines (or re-defines) the global frame; no alignment
  bool rejected = false;
  std::string reason;               // why rejected (engine failure or implausible alignment)
  AlignmentReport alignment;        // S_W_L = identity for the first window of a chain
  ScaleEstimate scale;              // in force for this window's outputs
  std::vector<FrameOutput> frames;  // outputs finalised by this window, by keyframe id
  std::string engine_name;
  double inference_ms = 0.0;  // the engine's own figure
  double alignment_ms = 0.0;
  double output_ms = 0.0;
};

struct PipelineStats {
  std::uint64_t frames_in = 0;
  std::uint64_t keyframes = 0;
  std::uint64_t frames_dropped = 0;  // by the buffer (engine behind)
  std::uint64_t windows = 0;
  std::uint64_t windows_rejected = 0;
  std::uint64_t frames_output = 0;
  double last_disparity_px = 0.0;
};

// The streaming facade driven by the nodelet and the offline tool:
//   frames -> keyframe gate -> bounded buffer -> windows (N, K shared) -> engine ->
//   alignment to the global frame -> per-frame outputs (one per keyframe) + trajectory.
//
// Threading: enqueue() may be called from a producer thread (it only runs the keyframe gate
// and the drop-oldest buffer); process(), flush(), reset() and the accessors belong to one
// worker thread. push() = enqueue() + process() for single-threaded drivers.
// The engine is borrowed and must outlive the pipeline.
class Pipeline {
 public:
  using Config = PipelineConfig;
  // Throws carve::Error naming the first invalid field.
  Pipeline(const Config& config, WindowEngine& engine);

  // Keyframe gate + buffer. Returns whether the frame became a keyframe.
  bool enqueue(Frame frame);
  // Runs every full window the buffered keyframes make.
  std::vector<WindowResult> process();
  std::vector<WindowResult> push(Frame frame);
  // End of sequence: the tail window (if any new keyframes wait) and held outputs.
  std::vector<WindowResult> flush();
  // Forget everything (e.g. on a jump back in time); stats are kept.
  void reset();

  PipelineStats stats() const;
  ScaleEstimate scale() const { return scale_.estimate(); }
  // Emitted keyframe poses in chain units; multiply translations by scale().scale for output.
  const Trajectory& trajectory() const { return trajectory_; }
  const Config& config() const { return config_; }

 private:
  struct Candidate {
    Frame frame;
    engine::FramePrediction prediction;
    Eigen::Isometry3d T_W_C;  // chain units
    double depth_scale = 1.0;
    int window_id = 0;
    std::int64_t keyframe_id = 0;
    double mean_confidence = 0.0;
  };

  WindowResult runWindow(const Window& window);
  void emit(Candidate& candidate, WindowResult* result);
  void releaseHeld(bool all, WindowResult* result);

  const Config config_;
  WindowEngine& engine_;
  FrameBuffer buffer_;
  std::mutex gate_mutex_;  // the keyframe gate (producer side)
  mutable std::mutex stats_mutex_;
  KeyframeSelector selector_;
  WindowScheduler scheduler_;
  WindowAligner aligner_;
  FrameOutputBuilder builder_;
  MetricScaleEstimator scale_;
  Trajectory trajectory_;

  std::map<std::int64_t, AnchorFrame> anchors_;  // last accepted window's frames, global
  std::map<std::int64_t, Candidate> held_;       // outputs waiting for the next window
  std::optional<double> previous_scale_;
  bool chain_started_ = false;
  PipelineStats stats_;
};

}  // namespace carve::stream
