#pragma once

#include <string>
#include <utility>
#include <vector>

#include "carve_ros/core/engine/window_prediction.h"
#include "carve_ros/core/geometry/pinhole_camera.h"

namespace carve::stream {

// Where the pipeline takes each frame's intrinsics from. kEstimated: the network's own camera
// (frame.calibration is ignored). kCalibrated: frame.calibration, and a window with a frame
// lacking it is rejected. kAuto: frame.calibration where a frame has one, else the network's.
enum class IntrinsicsMode { kEstimated, kCalibrated, kAuto };
// How a prediction is made consistent with a calibrated focal length f_cal when the network
// assumed f_net. Both keep every pixel's ray direction consistent with the calibrated camera:
// kKeepDepth keeps the depth head's z and rescales the point map's lateral x/y by f_net/f_cal
// (right when the network's depth is right and only its FoV is wrong); kFocalRatio multiplies
// depth and the points' z by f_cal/f_net and keeps their lateral extent (right when the
// network's lateral geometry, i.e. the parallax it saw, is right and its depth follows its FoV).
enum class CalibratedDepth { kKeepDepth, kFocalRatio };

// {"estimated", "calibrated", "auto"}.
const std::vector<std::pair<std::string, IntrinsicsMode>>& intrinsicsModeNames();
IntrinsicsMode intrinsicsModeFromName(const std::string& name);  // throws carve::Error
std::string intrinsicsModeName(IntrinsicsMode mode);
// {"keep_depth", "focal_ratio"}.
const std::vector<std::pair<std::string, CalibratedDepth>>& calibratedDepthNames();
CalibratedDepth calibratedDepthFromName(const std::string& name);  // throws carve::Error
std::string calibratedDepthName(CalibratedDepth depth);

struct IntrinsicsConfig {
  IntrinsicsMode mode = IntrinsicsMode::kEstimated;
  // keep_depth: on the built-in scene with the ground-truth engine's FoV 10 % wrong it gave the
  // same depth abs-rel as focal_ratio, a slightly better Chamfer and about half the ATE (the
  // focal ratio rescales each window's depth against poses it leaves alone). A network whose
  // depth follows its own FoV error would favour focal_ratio instead.
  CalibratedDepth depth = CalibratedDepth::kKeepDepth;

  std::string validate() const;
};

// A calibration given at the source image's resolution, in the network's pixels: the same
// resize and crop/pad as the preprocessing (the inverse of originalCamera()). A calibration of
// another resolution than preprocess.original_* (a CameraInfo for a binned image) is first
// scaled to it. Throws carve::Error when the calibration or the preprocess info is invalid.
geometry::PinholeCamera networkCamera(const geometry::PinholeCamera& calibration,
                                      const engine::PreprocessInfo& preprocess);

// What applyCalibration() did to one frame.
struct CalibrationChange {
  geometry::PinholeCamera estimated;   // the network's own camera, network pixels
  geometry::PinholeCamera calibrated;  // the calibration, network pixels (now prediction.camera)
  double depth_factor = 1.0;           // applied to depth (1 for kKeepDepth)
  double focal_error = 0.0;            // estimated.fx / calibrated.fx - 1
};

// Re-expresses one frame's prediction for the calibrated camera (at the source resolution):
// prediction.camera becomes networkCamera(calibration), depth is kept or scaled by the focal
// ratio, and every point of the point map (window frame) is taken into the frame's camera,
// re-expressed so that it lies on the calibrated ray of the pixel it projected to under the
// network's camera, with the new depth, and taken back. Pose, confidences and rgb are kept. The
// point head and the depth head agree afterwards exactly as much as they did before. Throws
// carve::Error on an invalid calibration, camera or map type.
CalibrationChange applyCalibration(engine::FramePrediction& prediction,
                                   const geometry::PinholeCamera& calibration,
                                   CalibratedDepth depth);

}  // namespace carve::stream
