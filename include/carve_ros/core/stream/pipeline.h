#pragma once

#include <cstdint>
#include <map>
#include <mutex>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "carve_ros/core/common/frame.h"
#include "carve_ros/core/stream/calibration.h"
#include "carve_ros/core/stream/frame_buffer.h"
#include "carve_ros/core/stream/frame_output.h"
#include "carve_ros/core/stream/frame_output_builder.h"
#include "carve_ros/core/stream/keyframe_pose_store.h"
#include "carve_ros/core/stream/keyframe_selector.h"
#include "carve_ros/core/stream/metric_scale.h"
#include "carve_ros/core/stream/window_aligner.h"
#include "carve_ros/core/stream/window_engine.h"
#include "carve_ros/core/stream/window_scheduler.h"

namespace carve::stream {

// What a frame seen by two windows is published with. kFirst emits at once; the others hold a
// window's last K frames until the next window has seen them (latency of one window). kFuse:
// the mean of the windows' poses of the frame (their independent per-frame errors average out)
// with the newest window's depth and camera, which saw the frame nearer its reference frame.
enum class OverlapPolicy { kFirst, kLatest, kBestConfidence, kFuse };
// {"first", "latest", "best_confidence", "fuse"}.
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
  // Intrinsics: the network's own camera, or each frame's calibration (Frame::calibration),
  // applied to the window's prediction right after the engine and before alignment (see
  // applyCalibration()). kCalibrated rejects a window with a frame without a valid calibration.
  IntrinsicsConfig intrinsics;
  // kFirst: the newest frames' poses (and TF) at once. scripts/carve offline defaults to kFuse.
  OverlapPolicy overlap_policy = OverlapPolicy::kFirst;
  // Recovery: after this many consecutive rejected windows (any reason) the chain restarts
  // from the newest keyframes instead of aligning forever against stale shared frames (a
  // covered lens, a whip-pan). 0 = never restart. See "Segments" below.
  int max_rejected_windows = 3;
  // Keyframe poses kept by trajectory(): the newest N by keyframe id; 0 = all (offline runs).
  std::size_t max_trajectory_length = 0;

  std::string validate() const;  // all nested configs, prefixed with their field name
};

// What one window produced.
struct WindowResult {
  int window_id = 0;  // -1: flush() released held outputs without running a new window
  std::vector<std::int64_t> keyframe_ids;
  int num_shared = 0;
  bool is_flush = false;
  bool first_in_chain = false;  // defines (or re-defines) the global frame; no alignment
  // Segments: a run of windows chained by alignment. 0 for the first chain; +1 at every
  // recovery and at every reset(). A rejected window reports the segment it was tried in.
  int segment = 0;
  bool new_segment = false;    // the first accepted window of its segment
  std::string segment_reason;  // with new_segment: "start", "reset" or "recovery after ..."
  bool rejected = false;
  std::string reason;         // why rejected (engine failure or implausible alignment)
  AlignmentReport alignment;  // S_W_L: identity for a first window, the placement for a restart
  ScaleEstimate scale;        // in force for this window's outputs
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
  std::uint64_t recoveries = 0;            // chain restarts after max_rejected_windows
  std::uint64_t consecutive_rejected = 0;  // rejected windows since the last accepted one
  int segment = 0;  // the current segment (the next accepted window's after a restart)
  double last_disparity_px = 0.0;
};

// The streaming facade driven by the nodelet and the offline tool:
//   frames -> keyframe gate -> bounded buffer -> windows (N, K shared) -> engine ->
//   alignment to the global frame -> per-frame outputs (one per keyframe) + trajectory.
//
// Segments and recovery. A rejected window is rolled back: the next window shares the same
// anchored frames again, so one bad window (a blur, a flash) costs only its own new frames.
// After max_rejected_windows rejections in a row the shared frames are taken to be stale: the
// chain restarts, and the next window is formed from the newest keyframes only (the rejected
// window's last `overlap` new frames, then new ones; num_shared = 0) and accepted without
// alignment. It starts a new segment in the SAME global frame W, so the map and the trajectory
// continue instead of jumping (first_in_chain stays false, MapAnchor keeps its anchor): the
// segment's first camera is placed at the old chain's newest camera pose (constant-position
// assumption: the motion made while windows were rejected is not recovered) with the old
// chain's last window scale (windows are scale-normalised, so this keeps units close). The seam
// is where the error goes: a jump of up to the motion during the rejected stretch, never a
// reset of the map. The metric scale estimator keeps its samples (for external_trajectory the
// Umeyama fit then spans the seam, which biases it until new samples dominate). With a holding
// overlap policy the old chain's held outputs are released with the restarted chain's first
// accepted window. reset() instead forgets the chain (the next window is first_in_chain and
// re-defines W).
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
  // Runs the full windows the buffered keyframes make, at most max_windows of them. A driver
  // whose producer keeps enqueueing (the nodelet) asks for one at a time and publishes each
  // before the next, or the buffer would never drain and nothing would come out.
  std::vector<WindowResult> process(std::size_t max_windows = SIZE_MAX);
  std::vector<WindowResult> push(Frame frame);
  // End of sequence: the tail window (if any new keyframes wait) and held outputs.
  std::vector<WindowResult> flush();
  // Forget everything (e.g. on a jump back in time); stats are kept.
  void reset();

  PipelineStats stats() const;
  ScaleEstimate scale() const { return scale_.estimate(); }
  // Emitted keyframe poses in chain units; multiply translations by scale().scale for output.
  // The newest max_trajectory_length entries when that is > 0.
  const KeyframePoseStore& trajectory() const { return trajectory_; }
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
    std::optional<geometry::PinholeCamera> camera_estimated;  // set when calibrated
    int windows_fused = 1;  // kFuse: how many windows' poses T_W_C is the mean of
  };
  // kFuse: held takes newer's prediction, its pose the running mean of both.
  static void fuse(Candidate&& newer, Candidate* held);

  WindowResult runWindow(const Window& window);
  // Rolls the window back, or restarts the chain after too many rejections in a row.
  void reject(const Window& window, const std::string& reason, WindowResult* result);
  // S_W_L of a restarted chain's first window: its first camera at the old chain's newest pose.
  // Empty, or why the window cannot get the calibration kCalibrated asks for.
  std::string checkCalibration(const Window& window) const;
  geometry::Sim3 placeRestartedChain(const engine::WindowPrediction& prediction) const;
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
  KeyframePoseStore trajectory_;

  std::map<std::int64_t, AnchorFrame> anchors_;  // last accepted window's frames, global
  std::map<std::int64_t, Candidate> held_;       // outputs waiting for the next window
  std::optional<double> previous_scale_;
  std::optional<Eigen::Isometry3d> newest_T_W_C_;  // the chain's newest camera (chain units)
  bool chain_started_ = false;
  bool segment_started_ = false;  // the current segment has an accepted window
  std::string segment_reason_ = "start";
  PipelineStats stats_;  // also holds segment, consecutive_rejected (under stats_mutex_)
};

}  // namespace carve::stream
