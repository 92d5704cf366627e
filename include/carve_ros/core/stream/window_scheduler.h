#pragma once

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "carve_ros/core/common/frame.h"

namespace carve::stream {

// Window size N and overlap K. Defaults follow the GPU budget (DESIGN.md §3: ~0.18 GB per
// 518-wide frame on top of ~2.5 GB weights: 16 frames fit any 8 GB card, and 4 shared frames
// give the aligner ~800k correspondences at 1/4 of the compute); on CPU one 518x392 frame costs
// seconds, so 8 frames with 2 shared keep a window under a minute while 2 shared frames still
// constrain rotation well.
struct WindowSchedulerConfig {
  int window_size = 16;
  int overlap = 4;

  static WindowSchedulerConfig gpuDefaults() { return {16, 4}; }
  static WindowSchedulerConfig cpuDefaults() { return {8, 2}; }
  std::string validate() const;
};

// A window handed to the engine: `frames` in order; the first `num_shared` were also in the
// previous window (and are already in the global frame).
struct Window {
  int id = 0;
  std::vector<Frame> frames;
  std::vector<std::int64_t> keyframe_ids;  // running keyframe number of each frame
  int num_shared = 0;
  bool is_flush = false;  // the tail, shorter than window_size
};

// Forms windows of N keyframes where each window starts with the last K keyframes of the
// previous one. Holds at most N frames.
class WindowScheduler {
 public:
  using Config = WindowSchedulerConfig;
  explicit WindowScheduler(const Config& config);

  // Adds a keyframe; returns a window once N frames (K shared + N-K new) are collected.
  std::optional<Window> push(Frame keyframe);
  // The tail: shared + whatever new keyframes are waiting, if there is at least one new one.
  std::optional<Window> flush();
  // The engine or aligner rejected `window`: its new frames are not in the global frame, so
  // the next window must share the frames `window` shared (its first num_shared) instead.
  void rollback(const Window& window);
  // The chain restarts after the rejected `window` (too many rejections in a row): the shared
  // frames are dropped and the last min(overlap, new) new frames of `window` become pending
  // (ahead of any that wait), so the next window has num_shared = 0 and starts from the newest
  // keyframes. Windows keep their cadence: the next one forms after window_size - those frames.
  void restart(const Window& window);
  void reset();

  // Keyframe ids the next window will share (held back by output policies that wait).
  std::vector<std::int64_t> nextSharedIds() const;
  std::size_t pendingNew() const { return pending_.size(); }
  int windowsEmitted() const { return next_id_; }

 private:
  Window makeWindow(bool is_flush);

  const Config config_;
  std::vector<Frame> shared_;
  std::vector<std::int64_t> shared_ids_;
  std::vector<Frame> pending_;
  std::vector<std::int64_t> pending_ids_;
  std::int64_t next_keyframe_id_ = 0;
  int next_id_ = 0;
};

}  // namespace carve::stream
