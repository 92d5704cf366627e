#include "carve_ros/core/stream/frame_output_reference.h"

#include <cmath>
#include <cstring>
#include <limits>
#include <vector>

#include <opencv2/imgproc.hpp>

#include "carve_ros/core/geometry/depth_consistency.h"
#include "carve_ros/core/geometry/rotation.h"
#include "carve_ros/core/geometry/unprojection.h"
#include "carve_ros/core/geometry/weighted_median.h"

namespace carve::stream {

ReferenceFrameOutput referenceFrameOutput(const Frame& frame, const engine::FramePrediction& p,
                                          const FrameOutputConfig& config, float to_output) {
  ReferenceFrameOutput s;
  std::vector<double> sample;  // valid pixels with even u and v
  double sum = 0.0;
  int n_valid = 0, n_consistent = 0;
  for (int v = 0; v < p.depth.rows; ++v) {
    for (int u = 0; u < p.depth.cols; ++u) {
      const float d = p.depth.at<float>(v, u), c = p.depth_conf.at<float>(v, u);
      if (!geometry::validDepth(d) || !std::isfinite(c)) continue;
      if (u % 2 == 0 && v % 2 == 0) sample.push_back(c);
      sum += c;
      ++n_valid;
    }
  }
  if (config.threshold_mode == ConfidenceThreshold::kAbsolute) {
    s.threshold = config.confidence_threshold;
  } else {
    s.threshold = config.confidence_threshold <= 0.0 || sample.empty()
                      ? -std::numeric_limits<double>::infinity()
                      : geometry::percentile(sample, config.confidence_threshold);
  }
  s.consistency = p.world_points.empty()
                      ? cv::Mat(p.depth.size(), CV_8UC1, cv::Scalar(255))
                      : geometry::depthPointConsistency(p.depth, p.camera,
                                                        geometry::poseFromCameraFromWorld(p.T_C_W),
                                                        p.world_points, config.consistency);
  s.mask = cv::Mat(p.depth.size(), CV_8UC1);
  s.depth = cv::Mat(p.depth.size(), CV_32FC1);
  for (int v = 0; v < p.depth.rows; ++v) {
    for (int u = 0; u < p.depth.cols; ++u) {
      const float d = p.depth.at<float>(v, u), c = p.depth_conf.at<float>(v, u);
      const bool valid = geometry::validDepth(d);
      const bool agrees = s.consistency.at<std::uint8_t>(v, u) == 255;
      n_consistent += valid && agrees ? 1 : 0;
      const bool keep =
          valid && c >= static_cast<float>(s.threshold) && (!config.use_consistency || agrees);
      s.mask.at<std::uint8_t>(v, u) = keep ? 255 : 0;
      s.depth.at<float>(v, u) = valid && (keep || !config.mask_depth)
                                    ? d * to_output
                                    : std::numeric_limits<float>::quiet_NaN();
    }
  }
  s.mean_confidence = n_valid > 0 ? sum / n_valid : 0.0;
  s.consistent_fraction = n_valid > 0 ? static_cast<double>(n_consistent) / n_valid : 1.0;
  // The source image at the network pixels: x = (u + offset_x) / scale_x (same for y).
  const engine::PreprocessInfo& pre = p.preprocess;
  cv::Mat map_x(p.depth.size(), CV_32FC1), map_y(p.depth.size(), CV_32FC1);
  for (int v = 0; v < p.depth.rows; ++v) {
    for (int u = 0; u < p.depth.cols; ++u) {
      map_x.at<float>(v, u) = static_cast<float>(
          (u + pre.offset_x) / (static_cast<double>(pre.resized_width) / pre.original_width));
      map_y.at<float>(v, u) = static_cast<float>(
          (v + pre.offset_y) / (static_cast<double>(pre.resized_height) / pre.original_height));
    }
  }
  cv::remap(frame.rgb, s.rgb, map_x, map_y, cv::INTER_LINEAR, cv::BORDER_CONSTANT,
            cv::Scalar(255, 255, 255));
  return s;
}

bool sameBytes(const cv::Mat& a, const cv::Mat& b) {
  if (a.size() != b.size() || a.type() != b.type()) return false;
  for (int v = 0; v < a.rows; ++v) {
    if (std::memcmp(a.ptr(v), b.ptr(v), a.cols * a.elemSize()) != 0) return false;
  }
  return true;
}

}  // namespace carve::stream
