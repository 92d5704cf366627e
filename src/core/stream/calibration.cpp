#include "carve_ros/core/stream/calibration.h"

#include <cmath>
#include <sstream>

#include <Eigen/LU>

#include "carve_ros/core/common/enum_names.h"
#include "carve_ros/core/common/error.h"

namespace carve::stream {

namespace {

std::string describe(const geometry::PinholeCamera& c) {
  std::ostringstream s;
  s << "fx " << c.fx << " fy " << c.fy << " cx " << c.cx << " cy " << c.cy << " " << c.width << "x"
    << c.height;
  return s.str();
}

bool finiteCamera(const geometry::PinholeCamera& c) {
  return c.valid() && std::isfinite(c.fx) && std::isfinite(c.fy) && std::isfinite(c.cx) &&
         std::isfinite(c.cy);
}

}  // namespace

const std::vector<std::pair<std::string, IntrinsicsMode>>& intrinsicsModeNames() {
  static const std::vector<std::pair<std::string, IntrinsicsMode>> kNames = {
      {"estimated", IntrinsicsMode::kEstimated},
      {"calibrated", IntrinsicsMode::kCalibrated},
      {"auto", IntrinsicsMode::kAuto}};
  return kNames;
}

IntrinsicsMode intrinsicsModeFromName(const std::string& name) {
  return enumFromName(intrinsicsModeNames(), name, "intrinsics mode");
}

std::string intrinsicsModeName(IntrinsicsMode mode) {
  return enumName(intrinsicsModeNames(), mode);
}

const std::vector<std::pair<std::string, CalibratedDepth>>& calibratedDepthNames() {
  static const std::vector<std::pair<std::string, CalibratedDepth>> kNames = {
      {"keep_depth", CalibratedDepth::kKeepDepth}, {"focal_ratio", CalibratedDepth::kFocalRatio}};
  return kNames;
}

CalibratedDepth calibratedDepthFromName(const std::string& name) {
  return enumFromName(calibratedDepthNames(), name, "calibrated depth");
}

std::string calibratedDepthName(CalibratedDepth depth) {
  return enumName(calibratedDepthNames(), depth);
}

std::string IntrinsicsConfig::validate() const {
  std::string out;
  if (intrinsicsModeName(mode) == "unknown") {
    out += "mode must be one of estimated, calibrated, auto, got " +
           std::to_string(static_cast<int>(mode)) + "; ";
  }
  if (calibratedDepthName(depth) == "unknown") {
    out += "depth must be one of keep_depth, focal_ratio, got " +
           std::to_string(static_cast<int>(depth)) + "; ";
  }
  return out;
}

geometry::PinholeCamera networkCamera(const geometry::PinholeCamera& calibration,
                                      const engine::PreprocessInfo& pre) {
  if (!finiteCamera(calibration)) {
    throw Error("networkCamera: expected a valid calibration (fx, fy > 0, a size), got " +
                describe(calibration));
  }
  if (pre.original_width <= 0 || pre.original_height <= 0 || pre.resized_width <= 0 ||
      pre.resized_height <= 0 || pre.network_width <= 0 || pre.network_height <= 0) {
    std::ostringstream why;
    why << "networkCamera: expected positive sizes in the preprocess info, got original "
        << pre.original_width << "x" << pre.original_height << ", resized " << pre.resized_width
        << "x" << pre.resized_height << ", network " << pre.network_width << "x"
        << pre.network_height;
    throw Error(why.str());
  }
  // A calibration of another resolution (binning, a scaled CameraInfo) first goes to the
  // source image's pixels.
  const geometry::PinholeCamera source =
      calibration.scaled(static_cast<double>(pre.original_width) / calibration.width,
                         static_cast<double>(pre.original_height) / calibration.height,
                         pre.original_width, pre.original_height);
  // Network u = x * sx - ox (see PreprocessInfo and originalCamera()).
  const double sx = static_cast<double>(pre.resized_width) / pre.original_width;
  const double sy = static_cast<double>(pre.resized_height) / pre.original_height;
  return geometry::PinholeCamera{source.fx * sx,
                                 source.fy * sy,
                                 source.cx * sx - pre.offset_x,
                                 source.cy * sy - pre.offset_y,
                                 pre.network_width,
                                 pre.network_height};
}

CalibrationChange applyCalibration(engine::FramePrediction& p,
                                   const geometry::PinholeCamera& calibration,
                                   CalibratedDepth depth) {
  if (p.depth.type() != CV_32FC1 || p.depth.empty()) {
    throw Error("applyCalibration: expected a CV_32FC1 depth map, got type " +
                std::to_string(p.depth.type()) + " of " + std::to_string(p.depth.cols) + "x" +
                std::to_string(p.depth.rows));
  }
  if (!finiteCamera(p.camera)) {
    throw Error("applyCalibration: the prediction's camera is invalid: " + describe(p.camera));
  }
  if (!p.world_points.empty() &&
      (p.world_points.type() != CV_32FC3 || p.world_points.size() != p.depth.size())) {
    throw Error("applyCalibration: expected CV_32FC3 world points of the depth's size " +
                std::to_string(p.depth.cols) + "x" + std::to_string(p.depth.rows));
  }
  engine::PreprocessInfo pre = p.preprocess;
  if (pre.original_width <= 0 || pre.resized_width <= 0) {
    // No preprocess info (as FrameOutputBuilder reads it): the source is the network's image.
    pre.original_width = pre.resized_width = p.depth.cols;
    pre.original_height = pre.resized_height = p.depth.rows;
    pre.offset_x = pre.offset_y = 0.0;
  }
  if (pre.network_width <= 0 || pre.network_height <= 0) {
    pre.network_width = p.depth.cols;
    pre.network_height = p.depth.rows;
  }
  CalibrationChange change;
  change.estimated = p.camera;
  change.calibrated = networkCamera(calibration, pre);
  if (change.calibrated.width != p.depth.cols || change.calibrated.height != p.depth.rows) {
    throw Error("applyCalibration: the preprocess info gives a network image of " +
                std::to_string(change.calibrated.width) + "x" +
                std::to_string(change.calibrated.height) + ", the depth map is " +
                std::to_string(p.depth.cols) + "x" + std::to_string(p.depth.rows));
  }
  const geometry::PinholeCamera& net = change.estimated;
  const geometry::PinholeCamera& cal = change.calibrated;
  change.focal_error = net.fx / cal.fx - 1.0;
  // One factor for both axes (depth is a scalar): the geometric mean of the two focal ratios.
  change.depth_factor = depth == CalibratedDepth::kFocalRatio
                            ? std::sqrt((cal.fx / net.fx) * (cal.fy / net.fy))
                            : 1.0;

  // A camera-frame point p projects to pixel K_net p / z; the re-expressed point lies on that
  // pixel's calibrated ray at the new depth: p' = s K_cal^-1 K_net p, linear in p (so points at
  // or behind the camera need no special case, NaN stays NaN).
  const Eigen::Matrix3d A = change.depth_factor * cal.K().inverse() * net.K();
  if (!p.world_points.empty()) {
    // World (window) frame: X_C = R X_W + t, so X_W' = R^-1 (A (R X_W + t) - t) = B X_W + c.
    const Eigen::Matrix3d R = p.T_C_W.leftCols<3>();
    const Eigen::Vector3d t = p.T_C_W.col(3);
    const Eigen::FullPivLU<Eigen::Matrix3d> lu(R);
    if (!lu.isInvertible()) throw Error("applyCalibration: the prediction's pose is singular");
    const Eigen::Matrix3d R_inv = lu.inverse();
    const Eigen::Matrix3d B = R_inv * A * R;
    const Eigen::Vector3d c = R_inv * (A * t - t);
    // A new buffer (the engine's may be shared), written in the one pass that reads the old.
    cv::Mat points(p.world_points.size(), CV_32FC3);
    for (int v = 0; v < points.rows; ++v) {
      const cv::Vec3f* in = p.world_points.ptr<cv::Vec3f>(v);
      cv::Vec3f* row = points.ptr<cv::Vec3f>(v);
      for (int u = 0; u < points.cols; ++u) {
        const Eigen::Vector3d X(in[u][0], in[u][1], in[u][2]);
        const Eigen::Vector3d Y = B * X + c;
        row[u] = cv::Vec3f(static_cast<float>(Y.x()), static_cast<float>(Y.y()),
                           static_cast<float>(Y.z()));
      }
    }
    p.world_points = points;
  }
  if (change.depth_factor != 1.0) p.depth = p.depth * change.depth_factor;
  p.camera = cal;
  return change;
}

}  // namespace carve::stream
