#pragma once

#include <cstdint>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include <Eigen/Geometry>
#include <opencv2/core.hpp>

#include "carve_ros/core/engine/window_prediction.h"
#include "carve_ros/core/geometry/pinhole_camera.h"
#include "carve_ros/core/geometry/robust_loss.h"
#include "carve_ros/core/geometry/sim3.h"

namespace carve::stream {

// How a window's frame L is tied to the global frame W through its shared frames.
enum class AlignMethod {
  // Scale = weighted median of depth ratios on the shared frames (robust, unbiased by depth
  // noise); then SE(3) by robust IRLS on same-pixel points, started from the shared-frame poses.
  kMedianScalePoints,
  // Scale as above; SE(3) = weighted mean of the per-frame pose offsets (no point fit).
  kMedianScalePoses,
  // Full Sim(3) Umeyama on same-pixel points with robust IRLS (the classic recipe).
  kSim3UmeyamaIrls,
};
// {"median_scale_points", "median_scale_poses", "sim3_umeyama_irls"}.
const std::vector<std::pair<std::string, AlignMethod>>& alignMethodNames();
AlignMethod alignMethodFromName(const std::string& name);  // throws carve::Error listing names
std::string alignMethodName(AlignMethod method);

struct WindowAlignerConfig {
  AlignMethod method = AlignMethod::kMedianScalePoints;
  geometry::RobustLoss loss = geometry::RobustLoss::kGemanMcClure;
  int irls_iterations = 10;
  // The IRLS iterations run on a regular subsample of about this many correspondences, then
  // two more on all of them (0: all in every iteration). A window has ~50k.
  int irls_sample = 12000;
  double loss_scale_k = 2.0;             // robust scale c = k * 1.4826 * median residual
  double min_relative_confidence = 0.1;  // keep pixels with conf > this * median conf (both)
  int pixel_stride = 4;                  // sample every stride-th pixel in u and v
  // A pair is an inlier when its 3D residual is within this fraction of its global depth
  // (the robust weights use the MAD scale; this is what the report counts and gates on).
  double inlier_relative_depth = 0.05;
  // Plausibility: a window that fails any of these is rejected, not chained.
  int min_inliers = 200;
  double min_inlier_fraction = 0.3;
  double max_relative_residual = 0.05;    // inlier RMS / median shared depth (global)
  double max_scale_jump = 8.0;            // s / previous s within [1/x, x] (gross failures only)
  double max_pose_rotation_deg = 5.0;     // shared-frame pose disagreement after alignment
  double max_pose_translation_rel = 0.2;  // ... relative to the median shared depth

  std::string validate() const;
};

// A shared frame as the global frame already knows it: pose and depth in global units, and
// the intrinsics it was unprojected with (reused for the new window's depth, so that both
// windows' points lie on the same rays).
struct AnchorFrame {
  std::int64_t keyframe_id = -1;
  Eigen::Isometry3d T_W_C = Eigen::Isometry3d::Identity();
  cv::Mat depth;       // CV_32FC1, global units
  cv::Mat confidence;  // CV_32FC1
  geometry::PinholeCamera camera;
};

struct AlignmentReport {
  bool ok = false;
  std::string reason;  // why it was rejected; empty when ok
  AlignMethod method = AlignMethod::kMedianScalePoints;
  geometry::Sim3 S_W_L;  // window frame -> global frame
  int shared_frames = 0;
  int correspondences = 0;  // masked same-pixel pairs used
  int inliers = 0;
  double inlier_fraction = 0.0;
  double residual = 0.0;           // inlier RMS, global units
  double relative_residual = 0.0;  // residual / median shared depth
  double scale_jump = 1.0;         // s / previous s (1 when there is no previous)
  double pose_rotation_deg = 0.0;  // max over shared frames after alignment
  double pose_translation_rel = 0.0;
};

// window_aligner.cpp's buffers, reused from window to window.
struct WindowAlignerWorkspace;

// Aligns a new window to the global frame through the frames it shares with the chain.
class WindowAligner {
 public:
  using Config = WindowAlignerConfig;
  explicit WindowAligner(const Config& config);
  // A copy has the config and buffers of its own.
  WindowAligner(const WindowAligner& other);
  ~WindowAligner();

  // anchors[i] and shared[i] are the same frame. previous_scale: the last accepted window's
  // scale (for the jump check). Throws carve::Error when sizes disagree. The result depends on
  // the arguments only: the buffers it reuses (one call at a time; a concurrent call works on
  // buffers of its own) carry nothing from one window to the next.
  AlignmentReport align(const std::vector<AnchorFrame>& anchors,
                        const std::vector<engine::FramePrediction>& shared,
                        std::optional<double> previous_scale = std::nullopt) const;

  const Config& config() const { return config_; }

 private:
  const Config config_;
  // A window's ~50k correspondences in fresh arrays would fault ~4 MB of new pages per window.
  std::unique_ptr<WindowAlignerWorkspace> workspace_;
  mutable std::mutex workspace_mutex_;
};

}  // namespace carve::stream
