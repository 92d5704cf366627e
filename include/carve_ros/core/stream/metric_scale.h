#pragma once

#include <cstdint>
#include <deque>
#include <string>
#include <utility>
#include <vector>

#include <Eigen/Geometry>
#include <opencv2/core.hpp>

#include "carve_ros/core/common/frame.h"
#include "carve_ros/core/engine/window_prediction.h"
#include "carve_ros/core/geometry/sim3.h"

namespace carve::stream {

// Where the metric scale of the outputs comes from. The network's scale is normalised per
// window; the chain carries the first window's scale unless one of these fixes it.
enum class ScaleMode {
  kNone,                // window-normalised units, flagged as not metric
  kFixed,               // a known factor (e.g. from a calibration run)
  kMetricDepth,         // median ratio against a metric depth image on the frame
  kExternalTrajectory,  // Umeyama on camera centres against odometry / TF / ground-truth poses
};
// {"none", "fixed", "metric_depth", "external_trajectory"}.
const std::vector<std::pair<std::string, ScaleMode>>& scaleModeNames();
ScaleMode scaleModeFromName(const std::string& name);  // throws carve::Error listing names
std::string scaleModeName(ScaleMode mode);

struct MetricScaleConfig {
  ScaleMode mode = ScaleMode::kNone;
  double fixed_scale = 1.0;         // kFixed: metres per chain unit
  int min_depth_pixels = 200;       // kMetricDepth: valid pixel pairs a frame needs to count
  int pixel_stride = 4;             // kMetricDepth: sampling of the network grid
  int min_trajectory_poses = 3;     // kExternalTrajectory: pairs needed before an estimate
  double min_baseline_m = 0.05;     // kExternalTrajectory: spread of the external centres
  std::size_t max_samples = 10000;  // per-frame ratios / pose pairs kept (oldest dropped)

  std::string validate() const;
};

// Part of every output: which mode is in force and what it gives now.
struct ScaleEstimate {
  ScaleMode mode = ScaleMode::kNone;
  double scale = 1.0;    // output units per chain unit (metres when metric)
  bool metric = false;   // true once the mode has produced a metric value
  int samples = 0;       // frames (depth) or pose pairs (trajectory) behind the value
  geometry::Sim3 S_E_W;  // kExternalTrajectory: chain frame -> external frame
  // Since the last reset, in the two reference modes: frames that came without a reference
  // (no metric depth image, e.g. none at the image's stamp; no external pose), and frames
  // whose reference could not be used (wrong image type, fewer than min_depth_pixels valid
  // pixel pairs, e.g. a saturated or empty depth image).
  std::uint64_t missing_references = 0;
  std::uint64_t unusable_references = 0;
};

// Observes the chain's outputs against metric references and keeps the current scale.
// Metric depth: frame.ground_truth.depth_m (CV_32FC1 metres, NaN/0/inf invalid; or CV_16UC1
// millimetres, 0 invalid and 65535 saturated = invalid; REP 118), at the source image's
// resolution or any resolution proportional to it; network pixel centres are mapped to the
// depth pixel that contains them. Each frame gives the median metric / chain ratio of its valid
// pixels; the scale is the median over frames. External trajectory: frame.ground_truth.T_W_C
// (the ROS layer fills it from TF/odometry); Sim(3) Umeyama on the camera centres once the
// external centres spread over min_baseline_m (RMS about their mean); a straight-line path
// (collinear centres, where the rotation about the line is undetermined) still gives the
// scale, with S_E_W's rotation taken as the smallest one that maps the lines.
class MetricScaleEstimator {
 public:
  using Config = MetricScaleConfig;
  explicit MetricScaleEstimator(const Config& config);

  // depth: CV_32FC1 at network resolution; depth * to_chain is in chain units; preprocess
  // maps it back to the source image. A no-op unless the mode is kMetricDepth.
  void observeDepth(const cv::Mat& depth, double to_chain, const engine::PreprocessInfo& preprocess,
                    const Frame& frame);
  // T_W_C in chain units; uses frame.ground_truth.T_W_C when present.
  void observePose(const Eigen::Isometry3d& T_W_C, const Frame& frame);
  // Feeds an external pose for a camera whose chain pose is T_W_C (e.g. odometry by stamp).
  void observeExternalPose(const Eigen::Isometry3d& T_W_C, const Eigen::Isometry3d& T_E_C);
  ScaleEstimate estimate() const;
  void reset();

 private:
  const Config config_;
  std::deque<double> frame_ratios_;
  std::deque<std::pair<Eigen::Vector3d, Eigen::Vector3d>> centres_;  // (chain, external)
  std::uint64_t missing_ = 0;
  std::uint64_t unusable_ = 0;
};

}  // namespace carve::stream
