#pragma once

#include <cstdint>
#include <string>

#include <Eigen/Geometry>
#include <opencv2/core.hpp>

#include "carve_ros/core/common/frame.h"
#include "carve_ros/core/geometry/pinhole_camera.h"
#include "carve_ros/core/stream/metric_scale.h"

namespace carve::stream {

// One keyframe in the global frame, in the units of `scale` (metres when scale.metric).
struct FrameOutput {
  std::int64_t stamp_ns = 0;
  std::int64_t index = 0;        // source sequence index
  std::int64_t keyframe_id = 0;  // running keyframe number
  int window_id = 0;             // the window this output was taken from
  std::string name;

  Eigen::Isometry3d T_W_C = Eigen::Isometry3d::Identity();  // camera (optical) -> global

  // The calibrated camera when `calibrated`, else the network's estimate.
  geometry::PinholeCamera camera;           // of depth/confidence/mask/rgb below
  geometry::PinholeCamera camera_network;   // at the network's resolution
  geometry::PinholeCamera camera_original;  // the source image's (crop/resize undone)
  // Calibrated intrinsics (PipelineConfig::intrinsics): the prediction was re-expressed for the
  // frame's calibration. camera_estimated is the network's own camera at network resolution
  // (= camera_network when not calibrated); focal_error = its fx / the calibrated fx - 1, both
  // at network resolution (0 when not calibrated).
  bool calibrated = false;
  geometry::PinholeCamera camera_estimated;
  double focal_error = 0.0;

  cv::Mat depth;        // CV_32FC1; NaN where invalid (and where masked, if configured)
  cv::Mat confidence;   // CV_32FC1 depth confidence (>= 1 for the network)
  cv::Mat mask;         // CV_8UC1 255 = valid depth, confident and consistent
  cv::Mat consistency;  // CV_8UC1 255 = point head agrees with unprojected depth
  cv::Mat rgb;          // CV_8UC3 RGB at the depth's resolution (empty if not kept)

  // The input frame this output came from (shares its pixels): what a loop window re-runs.
  Frame source;

  double confidence_threshold = 0.0;  // the absolute value applied to this frame
  double consistent_fraction = 1.0;   // of valid depth pixels
  double mean_confidence = 0.0;       // over valid depth pixels (best-confidence policy)
  ScaleEstimate scale;                // the metric scale in force for this output
};

}  // namespace carve::stream
