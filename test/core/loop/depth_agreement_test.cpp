#include "carve_ros/core/loop/depth_agreement.h"

#include <cmath>
#include <limits>
#include <string>

#include <gtest/gtest.h>

#include "carve_ros/core/common/error.h"

namespace carve::loop {
namespace {

geometry::PinholeCamera camera() { return {80.0, 80.0, 39.5, 29.5, 80, 60}; }

// The depth of a wall facing the camera at `distance` metres, in `units` per metre.
cv::Mat wall(double distance, double units = 1.0) {
  return cv::Mat(60, 80, CV_32FC1, cv::Scalar(static_cast<float>(distance * units)));
}

geometry::Sim3 shiftX(double x) {
  geometry::Sim3 S;
  S.t = Eigen::Vector3d(x, 0.0, 0.0);
  return S;
}

TEST(DepthAgreement, TheSameViewAgreesEverywhere) {
  const DepthAgreement r = measureDepthAgreement(wall(2.0), camera(), wall(2.0), camera(), {});
  EXPECT_EQ(r.samples, 20 * 15);  // stride 4 over 80x60
  EXPECT_EQ(r.covisible, r.samples);
  EXPECT_EQ(r.agreeing, r.samples);
  EXPECT_DOUBLE_EQ(r.agreeingFraction(), 1.0);
}

TEST(DepthAgreement, AWideBaselineWithItsTruePoseAgreesOnWhatBothSee) {
  // b stands 0.5 m to the right of a: half of b's view (2 m wide at 2 m) is outside a's image,
  // what both see lies on one wall.
  const DepthAgreement r =
      measureDepthAgreement(wall(2.0), camera(), wall(2.0), camera(), shiftX(0.5));
  EXPECT_NEAR(r.covisibleFraction(), 0.75, 0.06);
  EXPECT_DOUBLE_EQ(r.agreeingFraction(), 1.0);
}

TEST(DepthAgreement, AWrongPoseOrScaleDoesNot) {
  geometry::Sim3 closer;  // b's wall placed 20 % in front of a's
  closer.t = Eigen::Vector3d(0.0, 0.0, -0.4);
  const DepthAgreement front =
      measureDepthAgreement(wall(2.0), camera(), wall(2.0), camera(), closer);
  EXPECT_EQ(front.agreeing, 0);
  EXPECT_EQ(front.in_front, front.covisible);
  EXPECT_GT(front.covisible, 0);
  geometry::Sim3 turned;  // 20 degrees about the vertical: the wall seen slanted
  turned.R = Eigen::AngleAxisd(20.0 * M_PI / 180.0, Eigen::Vector3d::UnitY()).toRotationMatrix();
  const DepthAgreement slant =
      measureDepthAgreement(wall(2.0), camera(), wall(2.0), camera(), turned);
  EXPECT_LT(slant.agreeingFraction(), 0.6);
  // b's units are centimetres: only the pose that carries its scale agrees.
  EXPECT_EQ(measureDepthAgreement(wall(2.0), camera(), wall(2.0, 100.0), camera(), {}).agreeing, 0);
  geometry::Sim3 to_metres;
  to_metres.scale = 0.01;
  EXPECT_DOUBLE_EQ(measureDepthAgreement(wall(2.0), camera(), wall(2.0, 100.0), camera(), to_metres)
                       .agreeingFraction(),
                   1.0);
}

TEST(DepthAgreement, InvalidDepthIsNeitherSampledNorMatched) {
  cv::Mat b = wall(2.0);
  b(cv::Rect(0, 0, 40, 60)).setTo(std::numeric_limits<float>::quiet_NaN());  // b's left half
  cv::Mat a = wall(2.0);
  a(cv::Rect(40, 0, 40, 60)).setTo(0.0f);  // a's right half
  const DepthAgreement r = measureDepthAgreement(a, camera(), b, camera(), {});
  EXPECT_EQ(r.samples, 10 * 15);
  EXPECT_EQ(r.covisible, 0);
  EXPECT_DOUBLE_EQ(r.agreeingFraction(), 0.0);
}

TEST(DepthAgreement, BadInputNamesTheMap) {
  try {
    measureDepthAgreement(cv::Mat(60, 80, CV_16UC1), camera(), wall(2.0), camera(), {});
    FAIL() << "no error";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("depth_a"), std::string::npos) << e.what();
  }
  geometry::PinholeCamera bad = camera();
  bad.width = 0;
  EXPECT_THROW(measureDepthAgreement(wall(2.0), camera(), wall(2.0), bad, {}), Error);
  DepthAgreementConfig config;
  config.tolerance = 0.0;
  EXPECT_THROW(measureDepthAgreement(wall(2.0), camera(), wall(2.0), camera(), {}, config), Error);
}

}  // namespace
}  // namespace carve::loop
