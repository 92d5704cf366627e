#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

namespace carve::stream {

struct KeyframeSelectorConfig {
  // Mean optical-flow disparity (px, measured at network_width) a frame must reach from the last
  // keyframe. 0 accepts every frame. DESIGN.md §3 suggests 25-50 px at 518.
  double min_disparity_px = 30.0;
  int network_width = 518;
  // Flow is measured on a copy downscaled to this width (cheaper); disparities are rescaled to
  // network_width before the comparison.
  int analysis_width = 259;
  int max_interval = 10;  // accept at least every max_interval-th frame (0 = never forced)
  int max_corners = 200;  // LK tracks on Shi-Tomasi corners of the keyframe...
  int grid_step_px = 16;  // ...topped up by a grid at analysis resolution if too few
  double min_tracked_fraction = 0.3;  // fewer tracked points = scene changed: accept

  std::string validate() const;
};

struct KeyframeDecision {
  bool keyframe = false;
  double disparity_px = 0.0;  // at network_width; 0 for the first frame
  int tracked = 0;
  std::string reason;  // "first", "disparity", "max_interval", "lost_track",
                       // "duplicate", "gate_off"
};

// Gates near-duplicate frames (they add no baseline and cause drift): a frame becomes a keyframe
// when the sparse LK flow from the last keyframe is large enough, or after max_interval frames.
// Memory: one downscaled grey image and its corners.
class KeyframeSelector {
 public:
  using Config = KeyframeSelectorConfig;
  explicit KeyframeSelector(const Config& config);

  // rgb: CV_8UC3 (RGB) or CV_8UC1, any size. Accepting a frame makes it the new reference.
  KeyframeDecision consider(const cv::Mat& rgb);
  void reset();

 private:
  cv::Mat toAnalysisGrey(const cv::Mat& rgb) const;

  const Config config_;
  cv::Mat reference_;
  std::vector<cv::Point2f> reference_points_;
  int since_keyframe_ = 0;
};

}  // namespace carve::stream
