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
};

}  // namespace carve::stream
