#pragma once

#include <cstdint>
#include <optional>
#include <string>

#include <Eigen/Geometry>
#include <opencv2/core.hpp>

#include "carve_ros/core/geometry/pinhole_camera.h"

namespace carve {

// Ground truth a dataset may carry for a frame (7-Scenes, TUM, the built-in scene, a bag with
// depth and TF). Each part is optional: a depth-only or pose-only source is fine.
struct FrameGroundTruth {
  cv::Mat depth_m;                         // CV_32FC1 metres, NaN or 0 = invalid; may be empty
  std::optional<Eigen::Isometry3d> T_W_C;  // camera (optical) to world
  std::optional<geometry::PinholeCamera> camera;  // intrinsics of rgb (and of depth_m if set)
};

// One camera frame entering the pipeline.
struct Frame {
  std::int64_t stamp_ns = 0;  // source stamp (message header or dataset timestamp)
  std::int64_t index = 0;     // position in the source sequence
  cv::Mat rgb;                // CV_8UC3, RGB channel order
  std::string name;           // source name for reports (file name, "seq/000123")
  FrameGroundTruth ground_truth;
  // Calibrated camera of rgb (CameraInfo, a dataset's intrinsics), at the rgb resolution; used
  // when the pipeline's intrinsics mode asks for it.
  std::optional<geometry::PinholeCamera> calibration;
};

}  // namespace carve
