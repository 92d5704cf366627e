#include "carve_ros/core/common/camera_intrinsics.h"

#include <gtest/gtest.h>

#include <limits>
#include <string>

#include "carve_ros/core/common/error.h"

namespace carve {
namespace {

CameraInfoFields calibrated() {
  CameraInfoFields info;
  info.width = 640;
  info.height = 480;
  info.distortion_model = "plumb_bob";
  info.D = {0.1, -0.2, 0.0, 0.0, 0.0};
  info.K = {525.0, 0.0, 319.5, 0.0, 526.0, 239.5, 0.0, 0.0, 1.0};
  info.P = {525.0, 0.0, 319.5, 0.0, 0.0, 526.0, 239.5, 0.0, 0.0, 0.0, 1.0, 0.0};
  return info;
}

std::string errorOf(const CameraInfoFields& info) {
  try {
    checkCameraIntrinsics(info);
  } catch (const Error& e) {
    return e.what();
  }
  return "accepted";
}

TEST(CameraIntrinsics, CalibratedCameraGivesItsK) {
  const CameraIntrinsics k = checkCameraIntrinsics(calibrated());
  EXPECT_EQ(k.fx, 525.0);
  EXPECT_EQ(k.fy, 526.0);
  EXPECT_EQ(k.cx, 319.5);
  EXPECT_EQ(k.cy, 239.5);
  EXPECT_EQ(k.width, 640);
  EXPECT_EQ(k.height, 480);
  EXPECT_EQ(cameraIntrinsicsProblem(calibrated()), "");
  CameraInfoFields no_d = calibrated();
  no_d.D.clear();  // many drivers publish an empty D
  EXPECT_EQ(errorOf(no_d), "accepted");
}

TEST(CameraIntrinsics, FocalLengthsMustBePositive) {
  CameraInfoFields info = calibrated();
  info.K[0] = 0.0;
  EXPECT_EQ(errorOf(info), "camera_info: K[0] (fx) must be > 0, got 0 (an uncalibrated camera)");
  info.K[0] = -525.0;
  EXPECT_EQ(errorOf(info), "camera_info: K[0] (fx) must be > 0, got -525");
  info = calibrated();
  info.K[4] = -1.0;
  EXPECT_EQ(errorOf(info), "camera_info: K[4] (fy) must be > 0, got -1");
  info.K = {};  // the uncalibrated convention: all zero
  EXPECT_NE(errorOf(info).find("K[0] (fx)"), std::string::npos);
}

TEST(CameraIntrinsics, NonFiniteEntriesAreNamed) {
  const double nan = std::numeric_limits<double>::quiet_NaN();
  const double inf = std::numeric_limits<double>::infinity();
  CameraInfoFields info = calibrated();
  info.K[0] = nan;
  EXPECT_EQ(errorOf(info), "camera_info: K[0] must be finite, got nan");
  info = calibrated();
  info.K[5] = inf;  // cy
  EXPECT_EQ(errorOf(info), "camera_info: K[5] must be finite, got inf");
  info = calibrated();
  info.K[2] = -nan;  // cx
  EXPECT_NE(errorOf(info).find("K[2] must be finite"), std::string::npos);
  info = calibrated();
  info.P[3] = nan;
  EXPECT_EQ(errorOf(info), "camera_info: P[3] must be finite, got nan");
  info = calibrated();
  info.D[1] = inf;
  EXPECT_EQ(errorOf(info), "camera_info: D[1] must be finite, got inf");
}

TEST(CameraIntrinsics, SizesMustBeUsable) {
  CameraInfoFields info = calibrated();
  info.width = 0;
  EXPECT_EQ(errorOf(info), "camera_info: width and height must be > 0, got 0x480");
  info = calibrated();
  info.height = 0;
  EXPECT_NE(errorOf(info).find("got 640x0"), std::string::npos);
  info = calibrated();
  info.width = 4000000000u;  // does not fit an int
  EXPECT_NE(errorOf(info).find("4000000000x480: aspect ratio"), std::string::npos);
}

TEST(CameraIntrinsics, RectifiedImagesUseP) {
  CameraInfoFields info = calibrated();
  // A rectified camera's P differs from K (image_proc scales it to keep the valid pixels).
  info.P = {500.0, 0.0, 310.0, 0.0, 0.0, 501.0, 230.0, 0.0, 0.0, 0.0, 1.0, 0.0};
  const CameraIntrinsics k = checkCameraIntrinsics(info, CameraMatrix::kP);
  EXPECT_EQ(k.fx, 500.0);
  EXPECT_EQ(k.fy, 501.0);
  EXPECT_EQ(k.cx, 310.0);
  EXPECT_EQ(k.cy, 230.0);
  EXPECT_EQ(checkCameraIntrinsics(info).fx, 525.0);  // K by default
  info.P[5] = 0.0;
  EXPECT_EQ(cameraIntrinsicsProblem(info, CameraMatrix::kP), "P[5] (fy) must be > 0, got 0");
  EXPECT_EQ(cameraIntrinsicsProblem(info), "");
}

TEST(CameraIntrinsics, DistortionIsDescribedWhenPresent) {
  CameraInfoFields info = calibrated();
  EXPECT_EQ(distortionDescription(info), "plumb_bob distortion D = [0.1, -0.2, 0, 0, 0]");
  info.D = {0.0, 0.0, 0.0, 0.0, 0.0};
  EXPECT_EQ(distortionDescription(info), "");
  info.D.clear();
  EXPECT_EQ(distortionDescription(info), "");
  info.D = {0.01};
  info.distortion_model = "";
  EXPECT_EQ(distortionDescription(info), "(unnamed) distortion D = [0.01]");
  EXPECT_TRUE(rectifiableDistortionModel("plumb_bob"));
  EXPECT_TRUE(rectifiableDistortionModel("rational_polynomial"));
  EXPECT_TRUE(rectifiableDistortionModel("equidistant"));
  EXPECT_FALSE(rectifiableDistortionModel("fisheye"));
  EXPECT_FALSE(rectifiableDistortionModel(""));
}

}  // namespace
}  // namespace carve
