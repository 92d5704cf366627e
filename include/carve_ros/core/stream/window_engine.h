#pragma once

#include <string>
#include <vector>

#include "carve_ros/core/common/frame.h"
#include "carve_ros/core/engine/window_prediction.h"

namespace carve::stream {

// Anything that turns a window of frames into a WindowPrediction the way the network reports it:
// window-local world = the first frame's camera, scale normalised per window, intrinsics from FoV,
// maps at network resolution. Implemented by the network (NetworkWindowEngine) and by the
// ground-truth engine that replays a dataset's depth and poses.
class WindowEngine {
 public:
  virtual ~WindowEngine() = default;
  virtual engine::WindowPrediction predict(const std::vector<Frame>& frames) = 0;
  virtual std::string name() const = 0;

  // Shutdown mid-window (nodelet unload): a CPU forward takes seconds, so the thread that stops
  // the worker calls cancel() before joining it, and the predict() in progress on the worker
  // throws carve::Cancelled (error.h) at its next check point (between network blocks) instead
  // of finishing the window. The request stays until clearCancel(): a predict() that starts
  // after cancel() throws at once too, so stop-then-join has no race. Both may be called from
  // any thread. The default (an engine without check points) ignores them and finishes its
  // window.
  virtual void cancel() {}
  virtual void clearCancel() {}
};

}  // namespace carve::stream
