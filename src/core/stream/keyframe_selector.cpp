#include "carve_ros/core/stream/keyframe_selector.h"

#include <cmath>
#include <cstdint>
#include <sstream>

#include <opencv2/imgproc.hpp>
#include <opencv2/video/tracking.hpp>

#include "carve_ros/core/common/error.h"
#include "carve_ros/core/common/image_limits.h"

namespace carve::stream {

std::string KeyframeSelectorConfig::validate() const {
  std::ostringstream why;
  if (!(min_disparity_px >= 0.0))
    why << "min_disparity_px must be >= 0, got " << min_disparity_px << "; ";
  if (network_width < 14) why << "network_width must be >= 14, got " << network_width << "; ";
  if (analysis_width < 32) why << "analysis_width must be >= 32, got " << analysis_width << "; ";
  if (max_interval < 0) why << "max_interval must be >= 0, got " << max_interval << "; ";
  if (max_corners < 8) why << "max_corners must be >= 8, got " << max_corners << "; ";
  if (grid_step_px < 2) why << "grid_step_px must be >= 2, got " << grid_step_px << "; ";
  if (!(min_tracked_fraction >= 0.0 && min_tracked_fraction <= 1.0)) {
    why << "min_tracked_fraction must be in [0, 1], got " << min_tracked_fraction << "; ";
  }
  return why.str();
}

KeyframeSelector::KeyframeSelector(const Config& config) : config_(config) {
  if (const std::string err = config_.validate(); !err.empty()) {
    throw Error("KeyframeSelectorConfig: " + err);
  }
}

void KeyframeSelector::reset() {
  reference_.release();
  reference_points_.clear();
  since_keyframe_ = 0;
}

cv::Mat KeyframeSelector::toAnalysisGrey(const cv::Mat& rgb) const {
  if (rgb.empty() || rgb.depth() != CV_8U || (rgb.channels() != 3 && rgb.channels() != 1)) {
    std::ostringstream why;
    why << "KeyframeSelector: expected a CV_8UC3 (RGB) or CV_8UC1 image, got type " << rgb.type()
        << " of " << rgb.cols << "x" << rgb.rows;
    throw Error(why.str());
  }
  // The analysis image keeps the aspect ratio: a 1x20000 frame would be 256 x 5.1 M (review B9).
  if (static_cast<std::int64_t>(rgb.rows) > std::int64_t{kMaxImageAspectRatio} * rgb.cols) {
    throw Error("KeyframeSelector: image " + std::to_string(rgb.cols) + "x" +
                std::to_string(rgb.rows) + " is taller than " +
                std::to_string(kMaxImageAspectRatio) + ":1");
  }
  cv::Mat grey;
  if (rgb.channels() == 3) {
    cv::cvtColor(rgb, grey, cv::COLOR_RGB2GRAY);
  } else {
    grey = rgb;
  }
  const int w = config_.analysis_width;
  const int h =
      std::max(1, static_cast<int>(std::lround(static_cast<double>(rgb.rows) * w / rgb.cols)));
  cv::Mat small;
  cv::resize(grey, small, cv::Size(w, h), 0, 0, cv::INTER_AREA);
  return small;
}

KeyframeDecision KeyframeSelector::consider(const cv::Mat& rgb) {
  KeyframeDecision decision;
  if (config_.min_disparity_px <= 0.0) {  // gate off: every frame, and no image work
    decision.keyframe = true;
    decision.reason = "gate_off";
    return decision;
  }
  cv::Mat grey = toAnalysisGrey(rgb);
  const auto accept = [&](const char* reason) {
    decision.keyframe = true;
    decision.reason = reason;
    reference_ = grey;
    reference_points_.clear();
    cv::goodFeaturesToTrack(reference_, reference_points_, config_.max_corners, 0.01, 5.0);
    // Low texture: top up with a grid so the gate still measures something.
    if (static_cast<int>(reference_points_.size()) < config_.max_corners / 4) {
      const int step = config_.grid_step_px;
      for (int y = step / 2; y < reference_.rows; y += step) {
        for (int x = step / 2; x < reference_.cols; x += step) {
          reference_points_.emplace_back(static_cast<float>(x), static_cast<float>(y));
        }
      }
    }
    since_keyframe_ = 0;
    return decision;
  };
  if (reference_.empty() || reference_.size() != grey.size()) return accept("first");
  ++since_keyframe_;
  std::vector<cv::Point2f> tracked;
  std::vector<unsigned char> status;
  std::vector<float> error;
  cv::calcOpticalFlowPyrLK(reference_, grey, reference_points_, tracked, status, error,
                           cv::Size(21, 21), 3);
  double sum = 0.0;
  int n = 0;
  for (std::size_t i = 0; i < tracked.size(); ++i) {
    if (!status[i]) continue;
    const cv::Point2f d = tracked[i] - reference_points_[i];
    sum += std::sqrt(d.x * d.x + d.y * d.y);
    ++n;
  }
  decision.tracked = n;
  const double to_network = static_cast<double>(config_.network_width) / config_.analysis_width;
  decision.disparity_px = n > 0 ? sum / n * to_network : 0.0;
  if (n < config_.min_tracked_fraction * static_cast<double>(reference_points_.size())) {
    const double disparity = decision.disparity_px;
    accept("lost_track");
    decision.disparity_px = disparity;
    return decision;
  }
  if (decision.disparity_px >= config_.min_disparity_px) {
    const double disparity = decision.disparity_px;
    accept("disparity");
    decision.disparity_px = disparity;
    return decision;
  }
  if (config_.max_interval > 0 && since_keyframe_ >= config_.max_interval) {
    const double disparity = decision.disparity_px;
    accept("max_interval");
    decision.disparity_px = disparity;
    return decision;
  }
  decision.reason = "duplicate";
  return decision;
}

}  // namespace carve::stream
