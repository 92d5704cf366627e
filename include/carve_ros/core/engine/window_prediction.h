#pragma once

#include <string>
#include <vector>

#include <Eigen/Core>
#include <opencv2/core.hpp>

#include "carve_ros/core/geometry/pinhole_camera.h"

namespace carve::engine {

// How one input image became the network's input, so outputs can be mapped back:
// network pixel (u, v) came from original pixel ((u + offset_x) / scale_x, (v + offset_y) /
// scale_y) where offset is the crop offset in the resized image (crop mode), or minus the pad (pad
// mode).
struct PreprocessInfo {
  int original_width = 0;
  int original_height = 0;
  int resized_width = 0;  // after resize, before crop/pad
  int resized_height = 0;
  int network_width = 0;  // what the network saw
  int network_height = 0;
  double offset_x = 0.0;  // crop (+) or pad (-) offset, in resized pixels
  double offset_y = 0.0;
};

// The network's outputs for one frame of a window, torch-free so that streaming, mapping and
// the ROS layer never include Torch headers. All maps are at network resolution.
struct FramePrediction {
  cv::Mat depth;       // CV_32FC1, window scale
  cv::Mat depth_conf;  // CV_32FC1, >= 1
  // The point head: CV_32FC3 points in the window frame (= frame 0's camera) and their CV_32FC1
  // confidence; both empty when it was skipped (RunnerConfig::point_head): consumers must
  // accept that.
  cv::Mat world_points;
  cv::Mat world_points_conf;
  Eigen::Matrix<double, 3, 4> T_C_W = Eigen::Matrix<double, 3, 4>::Zero();  // camera-from-world
  geometry::PinholeCamera camera;  // from the predicted FoV, network pixels
  PreprocessInfo preprocess;
  cv::Mat rgb;  // CV_8UC3 RGB: the network's input pixels (network_width x network_height)
};

struct WindowPrediction {
  std::vector<FramePrediction> frames;
  double inference_ms = 0.0;
  std::string engine_name;  // "vggt", "carve", "tiny", "groundtruth"
};

}  // namespace carve::engine
