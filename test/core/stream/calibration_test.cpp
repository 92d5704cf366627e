#include "carve_ros/core/stream/calibration.h"

#include <cmath>

#include <gtest/gtest.h>

#include "carve_ros/core/common/error.h"
#include "carve_ros/core/geometry/depth_consistency.h"
#include "carve_ros/core/geometry/rotation.h"
#include "carve_ros/core/geometry/unprojection.h"
#include "carve_ros/core/stream/frame_output_builder.h"
#include "carve_ros/core/stream/pipeline.h"

namespace carve::stream {
namespace {

void expectCameraNear(const geometry::PinholeCamera& a, const geometry::PinholeCamera& b,
                      double tol = 1e-9) {
  EXPECT_NEAR(a.fx, b.fx, tol);
  EXPECT_NEAR(a.fy, b.fy, tol);
  EXPECT_NEAR(a.cx, b.cx, tol);
  EXPECT_NEAR(a.cy, b.cy, tol);
  EXPECT_EQ(a.width, b.width);
  EXPECT_EQ(a.height, b.height);
}

// The two layouts of the reference preprocessing for a 640x480 source.
// crop: resize to 518x389, crop rows to 518x378 (offset 5.5); pad: resize to 518x392 (the
// 14-multiple of 388.5), pad to 518x518 (63 rows on top).
engine::PreprocessInfo cropInfo() { return {640, 480, 518, 389, 518, 378, 0.0, 5.5}; }
engine::PreprocessInfo padInfo() { return {640, 480, 518, 392, 518, 518, 0.0, -63.0}; }

class Layouts : public ::testing::TestWithParam<engine::PreprocessInfo> {};

TEST_P(Layouts, NetworkCameraRoundTripsThroughOriginalCamera) {
  const engine::PreprocessInfo pre = GetParam();
  const geometry::PinholeCamera calibration{585.0, 581.0, 318.5, 242.25, 640, 480};
  const geometry::PinholeCamera net = networkCamera(calibration, pre);
  EXPECT_EQ(net.width, pre.network_width);
  EXPECT_EQ(net.height, pre.network_height);
  EXPECT_NEAR(net.fx, 585.0 * 518.0 / 640.0, 1e-9);
  EXPECT_NEAR(net.cy, 242.25 * pre.resized_height / 480.0 - pre.offset_y, 1e-9);
  expectCameraNear(originalCamera(net, pre), calibration);
  // A CameraInfo of a binned (half-size) image describes the same camera.
  const geometry::PinholeCamera half = calibration.scaled(0.5, 0.5, 320, 240);
  expectCameraNear(networkCamera(half, pre), net);
}

INSTANTIATE_TEST_SUITE_P(CropAndPad, Layouts, ::testing::Values(cropInfo(), padInfo()));

TEST(Calibration, InvalidInputIsAnError) {
  EXPECT_THROW(networkCamera(geometry::PinholeCamera{}, cropInfo()), Error);
  EXPECT_THROW(networkCamera({500, 500, 320, 240, 640, 480}, engine::PreprocessInfo{}), Error);
}

TEST(Calibration, NamesRoundTripAndUnknownNamesAreErrors) {
  for (const auto& [name, mode] : intrinsicsModeNames()) {
    EXPECT_EQ(intrinsicsModeFromName(name), mode);
    EXPECT_EQ(intrinsicsModeName(mode), name);
  }
  for (const auto& [name, depth] : calibratedDepthNames()) {
    EXPECT_EQ(calibratedDepthFromName(name), depth);
    EXPECT_EQ(calibratedDepthName(depth), name);
  }
  EXPECT_EQ(intrinsicsModeNames().size(), 3u);
  EXPECT_EQ(intrinsicsModeFromName("auto"), IntrinsicsMode::kAuto);
  EXPECT_EQ(calibratedDepthFromName("focal_ratio"), CalibratedDepth::kFocalRatio);
  try {
    intrinsicsModeFromName("guess");
    FAIL() << "no error";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("estimated, calibrated, auto"), std::string::npos);
  }
  EXPECT_THROW(calibratedDepthFromName("keep"), Error);

  IntrinsicsConfig config;
  EXPECT_TRUE(config.validate().empty());
  config.mode = static_cast<IntrinsicsMode>(7);
  EXPECT_NE(config.validate().find("mode"), std::string::npos);
  PipelineConfig pipeline;
  pipeline.intrinsics.depth = static_cast<CalibratedDepth>(9);
  EXPECT_NE(pipeline.validate().find("intrinsics: depth"), std::string::npos);
}

// A frame of a window as a network with a focal error would report it: exact depth of a
// tilted plane, the point head consistent with that depth under the WRONG camera (as the
// network's heads are with each other), a non-trivial pose in the window frame.
struct WrongFovFrame {
  engine::FramePrediction prediction;
  geometry::PinholeCamera true_network;  // the calibration in network pixels
  geometry::PinholeCamera calibration;   // at the source resolution
  Eigen::Isometry3d T_W_C;               // window frame <- camera
};

WrongFovFrame wrongFovFrame(double focal_factor) {
  WrongFovFrame f;
  f.prediction.preprocess = cropInfo();
  f.calibration = geometry::PinholeCamera{585.0, 585.0, 320.0, 240.0, 640, 480};
  f.true_network = networkCamera(f.calibration, f.prediction.preprocess);
  geometry::PinholeCamera wrong = f.true_network;
  wrong.fx *= focal_factor;
  wrong.fy *= focal_factor;
  wrong.cx = 0.5 * wrong.width;  // the network decodes a centred principal point
  wrong.cy = 0.5 * wrong.height;
  f.prediction.camera = wrong;
  cv::Mat depth(378, 518, CV_32FC1);
  for (int v = 0; v < depth.rows; ++v) {
    for (int u = 0; u < depth.cols; ++u) depth.at<float>(v, u) = 2.0f + 0.002f * u + 0.001f * v;
  }
  depth.at<float>(10, 10) = std::numeric_limits<float>::quiet_NaN();  // a hole stays a hole
  f.prediction.depth = depth;
  f.prediction.depth_conf = cv::Mat(depth.size(), CV_32FC1, cv::Scalar(5.0f));
  f.T_W_C = Eigen::Isometry3d::Identity();
  f.T_W_C.linear() = geometry::rotationFromAxisAngle(Eigen::Vector3d(0.1, -0.3, 0.2));
  f.T_W_C.translation() = Eigen::Vector3d(0.4, -0.2, 0.7);
  f.prediction.T_C_W = geometry::cameraFromWorldFromPose(f.T_W_C);
  f.prediction.world_points = geometry::unprojectDepth(depth, wrong, f.T_W_C);
  f.prediction.world_points_conf = f.prediction.depth_conf.clone();
  return f;
}

int consistentPixels(const engine::FramePrediction& p) {
  const cv::Mat ok = geometry::depthPointConsistency(
      p.depth, p.camera, geometry::poseFromCameraFromWorld(p.T_C_W), p.world_points, {0.01});
  return cv::countNonZero(ok);
}

double maxPointError(const cv::Mat& a, const cv::Mat& b) {
  double worst = 0.0;
  for (int v = 0; v < a.rows; ++v) {
    for (int u = 0; u < a.cols; ++u) {
      const cv::Vec3f p = a.at<cv::Vec3f>(v, u), q = b.at<cv::Vec3f>(v, u);
      if (!std::isfinite(p[0]) && !std::isfinite(q[0])) continue;
      worst = std::max(worst, static_cast<double>(cv::norm(p - q)));
    }
  }
  return worst;
}

TEST(Calibration, KeepDepthKeepsDepthAndTheHeadsAgree) {
  WrongFovFrame f = wrongFovFrame(1.1);
  const cv::Mat depth_before = f.prediction.depth.clone();
  const int valid = static_cast<int>(f.prediction.depth.total()) - 1;
  ASSERT_EQ(consistentPixels(f.prediction), valid);  // consistent under the network's camera
  // Under the calibrated camera the untouched point head disagrees with the depth head.
  engine::FramePrediction swapped = f.prediction;
  swapped.camera = f.true_network;
  ASSERT_LT(consistentPixels(swapped), valid / 2);

  const CalibrationChange change =
      applyCalibration(f.prediction, f.calibration, CalibratedDepth::kKeepDepth);
  expectCameraNear(f.prediction.camera, f.true_network);
  expectCameraNear(change.calibrated, f.true_network);
  EXPECT_NEAR(change.estimated.fx, 1.1 * f.true_network.fx, 1e-9);
  EXPECT_NEAR(change.focal_error, 0.1, 1e-9);
  EXPECT_EQ(change.depth_factor, 1.0);
  EXPECT_EQ(cv::norm(f.prediction.depth, depth_before, cv::NORM_INF | cv::NORM_RELATIVE), 0.0);
  EXPECT_EQ(consistentPixels(f.prediction), valid);
  // The point map is exactly the depth unprojected through the calibration.
  EXPECT_LT(maxPointError(f.prediction.world_points,
                          geometry::unprojectDepth(depth_before, f.true_network, f.T_W_C)),
            1e-4);
}

TEST(Calibration, FocalRatioScalesDepthAndKeepsLateralExtent) {
  WrongFovFrame f = wrongFovFrame(0.9);
  // Principal points equal, so "lateral kept" is exact in the camera frame.
  f.prediction.camera.cx = f.true_network.cx;
  f.prediction.camera.cy = f.true_network.cy;
  f.prediction.world_points =
      geometry::unprojectDepth(f.prediction.depth, f.prediction.camera, f.T_W_C);
  const cv::Mat depth_before = f.prediction.depth.clone();
  const cv::Mat points_C_before = geometry::unprojectDepth(depth_before, f.prediction.camera);

  const CalibrationChange change =
      applyCalibration(f.prediction, f.calibration, CalibratedDepth::kFocalRatio);
  const double ratio = 1.0 / 0.9;  // f_calibrated / f_network
  EXPECT_NEAR(change.depth_factor, ratio, 1e-12);
  EXPECT_NEAR(change.focal_error, -0.1, 1e-9);
  expectCameraNear(f.prediction.camera, f.true_network);
  for (int v = 0; v < depth_before.rows; v += 17) {
    for (int u = 0; u < depth_before.cols; u += 13) {
      if (!std::isfinite(depth_before.at<float>(v, u))) continue;
      EXPECT_NEAR(f.prediction.depth.at<float>(v, u), depth_before.at<float>(v, u) * ratio, 1e-5);
      // Camera-frame point: x, y as before, z scaled.
      const cv::Vec3f w = f.prediction.world_points.at<cv::Vec3f>(v, u);
      const Eigen::Vector3d p_C = f.T_W_C.inverse() * Eigen::Vector3d(w[0], w[1], w[2]);
      const cv::Vec3f q = points_C_before.at<cv::Vec3f>(v, u);
      EXPECT_NEAR(p_C.x(), q[0], 1e-4);
      EXPECT_NEAR(p_C.y(), q[1], 1e-4);
      EXPECT_NEAR(p_C.z(), q[2] * ratio, 1e-4);
    }
  }
  EXPECT_TRUE(std::isnan(f.prediction.depth.at<float>(10, 10)));
  EXPECT_EQ(consistentPixels(f.prediction), static_cast<int>(depth_before.total()) - 1);
}

TEST(Calibration, ShapesThatDoNotMatchThePreprocessingAreErrors) {
  WrongFovFrame f = wrongFovFrame(1.1);
  f.prediction.depth = cv::Mat(100, 100, CV_32FC1, cv::Scalar(1.0f));
  f.prediction.world_points.release();
  EXPECT_THROW(applyCalibration(f.prediction, f.calibration, CalibratedDepth::kKeepDepth), Error);
  WrongFovFrame g = wrongFovFrame(1.1);
  EXPECT_THROW(applyCalibration(g.prediction, geometry::PinholeCamera{0, 0, 0, 0, 640, 480},
                                CalibratedDepth::kKeepDepth),
               Error);
}

TEST(Calibration, FrameOutputReportsTheEstimateAndItsError) {
  WrongFovFrame f = wrongFovFrame(1.1);
  const CalibrationChange change =
      applyCalibration(f.prediction, f.calibration, CalibratedDepth::kKeepDepth);
  FrameOutputConfig config;
  config.resolution = DepthResolution::kOriginal;
  config.confidence_threshold = 0.0;
  const FrameOutputBuilder builder(config);
  const FrameOutput out = builder.build(Frame{}, f.prediction, f.T_W_C, 1.0, {}, change.estimated);
  EXPECT_TRUE(out.calibrated);
  EXPECT_NEAR(out.focal_error, 0.1, 1e-9);
  expectCameraNear(out.camera_estimated, change.estimated);
  expectCameraNear(out.camera_network, f.true_network);
  expectCameraNear(out.camera_original, f.calibration, 1e-9);
  expectCameraNear(out.camera, f.calibration, 1e-9);
  // All pixels consistent under the calibration (the consistency mask uses it).
  EXPECT_NEAR(out.consistent_fraction, 1.0, 1e-12);

  const FrameOutput plain = builder.build(Frame{}, f.prediction, f.T_W_C, 1.0, {});
  EXPECT_FALSE(plain.calibrated);
  EXPECT_EQ(plain.focal_error, 0.0);
  expectCameraNear(plain.camera_estimated, plain.camera_network);
}

}  // namespace
}  // namespace carve::stream
