#include "carve_ros/core/geometry/lens_distortion.h"

#include <gtest/gtest.h>

#include <string>
#include <vector>

#include <opencv2/calib3d.hpp>

#include "carve_ros/core/common/error.h"

namespace carve::geometry {
namespace {

using Model = LensDistortion::Model;

// Coefficient sets of real lenses: a webcam, a wide rational lens, a fisheye (T265-like).
LensDistortion webcam() { return {Model::kPlumbBob, {-0.25, 0.08, 0.001, -0.0015, 0.0}}; }
LensDistortion rational() {
  return {Model::kRationalPolynomial, {0.8, -0.05, 0.0008, 0.0005, -0.0003, 1.15, 0.12, -0.002}};
}
LensDistortion fisheye() { return {Model::kEquidistant, {-0.008, 0.044, -0.041, 0.0077}}; }

// Normalised points of a 90 x 70 degree image, on a grid.
std::vector<Eigen::Vector2d> grid(double half_x = 1.0, double half_y = 0.7) {
  std::vector<Eigen::Vector2d> points;
  for (int i = -10; i <= 10; ++i) {
    for (int j = -10; j <= 10; ++j) points.emplace_back(half_x * i / 10.0, half_y * j / 10.0);
  }
  return points;
}

class LensDistortionModels : public ::testing::TestWithParam<LensDistortion> {};

TEST_P(LensDistortionModels, UndistortInvertsDistortToTheDocumentedAccuracy) {
  const LensDistortion& lens = GetParam();
  ASSERT_EQ(lens.validate(), "");
  double worst = 0.0;
  for (const auto& xy : grid()) {
    const Eigen::Vector2d distorted = lens.distortNormalised(xy);
    double residual = 1.0;
    const Eigen::Vector2d back = lens.undistortNormalised(distorted, &residual);
    EXPECT_LT(residual, LensDistortion::kInverseTolerance) << xy.transpose();
    worst = std::max(worst, (back - xy).norm());
  }
  EXPECT_LT(worst, 1e-9) << LensDistortion::modelName(lens.model);
}

TEST_P(LensDistortionModels, DistortMovesPointsOffCentre) {
  const LensDistortion& lens = GetParam();
  EXPECT_FALSE(lens.isIdentity());
  EXPECT_GT((lens.distortNormalised({0.8, 0.5}) - Eigen::Vector2d(0.8, 0.5)).norm(), 0.01);
  EXPECT_LT(lens.distortNormalised({0.0, 0.0}).norm(), 1e-15);
}

INSTANTIATE_TEST_SUITE_P(Lenses, LensDistortionModels,
                         ::testing::Values(webcam(), rational(), fisheye()));

// cv::projectPoints with K = I and zero pose maps normalised points through the same model.
void expectMatchesProjectPoints(const LensDistortion& lens) {
  std::vector<cv::Point3d> object;
  for (const auto& xy : grid()) object.emplace_back(xy.x(), xy.y(), 1.0);
  std::vector<cv::Point2d> image;
  cv::projectPoints(object, cv::Vec3d(0, 0, 0), cv::Vec3d(0, 0, 0), cv::Matx33d::eye(),
                    lens.coefficients, image);
  ASSERT_EQ(image.size(), object.size());
  for (std::size_t i = 0; i < object.size(); ++i) {
    const Eigen::Vector2d ours = lens.distortNormalised({object[i].x, object[i].y});
    EXPECT_NEAR(ours.x(), image[i].x, 1e-12);
    EXPECT_NEAR(ours.y(), image[i].y, 1e-12);
  }
}

TEST(LensDistortion, PlumbBobMatchesOpenCvProjectPoints) { expectMatchesProjectPoints(webcam()); }

TEST(LensDistortion, PlumbBobWithFourCoefficientsMatchesOpenCv) {
  expectMatchesProjectPoints({Model::kPlumbBob, {-0.3, 0.1, -0.002, 0.001}});
}

TEST(LensDistortion, RationalPolynomialMatchesOpenCvProjectPoints) {
  expectMatchesProjectPoints(rational());
}

TEST(LensDistortion, EquidistantMatchesOpenCvFisheye) {
  const LensDistortion lens = fisheye();
  std::vector<cv::Point2d> undistorted, distorted;
  for (const auto& xy : grid(2.0, 1.5)) undistorted.emplace_back(xy.x(), xy.y());
  cv::fisheye::distortPoints(undistorted, distorted, cv::Matx33d::eye(), lens.coefficients);
  for (std::size_t i = 0; i < undistorted.size(); ++i) {
    const Eigen::Vector2d ours = lens.distortNormalised({undistorted[i].x, undistorted[i].y});
    EXPECT_NEAR(ours.x(), distorted[i].x, 1e-12);
    EXPECT_NEAR(ours.y(), distorted[i].y, 1e-12);
  }
}

TEST(LensDistortion, UndistortAgreesWithOpenCvUndistortPoints) {
  const LensDistortion lens = webcam();
  std::vector<cv::Point2d> distorted, undistorted;
  for (const auto& xy : grid(0.6, 0.45)) {
    const Eigen::Vector2d d = lens.distortNormalised(xy);
    distorted.emplace_back(d.x(), d.y());
  }
  // OpenCV's fixed-point iteration needs a criterion to get close to the exact inverse.
  cv::undistortPoints(
      distorted, undistorted, cv::Matx33d::eye(), lens.coefficients, cv::noArray(), cv::noArray(),
      cv::TermCriteria(cv::TermCriteria::COUNT | cv::TermCriteria::EPS, 200, 1e-14));
  for (std::size_t i = 0; i < distorted.size(); ++i) {
    const Eigen::Vector2d ours = lens.undistortNormalised({distorted[i].x, distorted[i].y});
    EXPECT_NEAR(ours.x(), undistorted[i].x, 1e-8);
    EXPECT_NEAR(ours.y(), undistorted[i].y, 1e-8);
  }
}

TEST(LensDistortion, ReportsAPointOutsideTheModelsImage) {
  // A strong barrel folds back at r ~ 1.15: radius 0.9 after distortion is never reached
  // (its maximum is ~0.77) and the inverse says so through its residual.
  const LensDistortion lens{Model::kPlumbBob, {-0.25, 0.0, 0.0, 0.0, 0.0}};
  double residual = 0.0;
  lens.undistortNormalised({0.9, 0.0}, &residual);
  EXPECT_GT(residual, LensDistortion::kInverseTolerance);
}

TEST(LensDistortion, NoneIsTheIdentity) {
  const LensDistortion none;
  EXPECT_TRUE(none.isIdentity());
  EXPECT_EQ(none.validate(), "");
  EXPECT_EQ(none.distortNormalised({0.3, -0.2}), Eigen::Vector2d(0.3, -0.2));
  EXPECT_EQ(none.undistortNormalised({0.3, -0.2}), Eigen::Vector2d(0.3, -0.2));
  EXPECT_TRUE((LensDistortion{Model::kPlumbBob, {0, 0, 0, 0, 0}}.isIdentity()));
  EXPECT_FALSE((LensDistortion{Model::kEquidistant, {0, 0, 0, 0}}.isIdentity()));
}

TEST(LensDistortion, NamesRoundTripAndUnknownNamesListTheValidOnes) {
  for (const Model model :
       {Model::kNone, Model::kPlumbBob, Model::kRationalPolynomial, Model::kEquidistant}) {
    EXPECT_EQ(LensDistortion::modelFromName(LensDistortion::modelName(model)), model);
  }
  try {
    LensDistortion::modelFromName("fisheye");
    FAIL() << "expected carve::Error";
  } catch (const Error& e) {
    const std::string what = e.what();
    EXPECT_NE(what.find("'fisheye'"), std::string::npos) << what;
    EXPECT_NE(what.find("plumb_bob, rational_polynomial, equidistant"), std::string::npos) << what;
  }
}

TEST(LensDistortion, ValidateNamesTheWrongCoefficientCount) {
  EXPECT_NE(LensDistortion({Model::kPlumbBob, {0.1, 0.2}}).validate().find("got 2"),
            std::string::npos);
  EXPECT_NE(LensDistortion({Model::kEquidistant, {0.1, 0.2, 0, 0, 0}}).validate().find("got 5"),
            std::string::npos);
  EXPECT_NE(LensDistortion({Model::kRationalPolynomial, {0, 0, 0, 0, 0}}).validate().find("8"),
            std::string::npos);
  EXPECT_NE(LensDistortion({Model::kNone, {0.1}}).validate(), "");
  EXPECT_NE(LensDistortion({Model::kPlumbBob, {0.1, NAN, 0, 0, 0}}).validate().find("finite"),
            std::string::npos);
  EXPECT_EQ(LensDistortion({Model::kNone, {0, 0, 0, 0, 0}}).validate(), "");  // a ROS "no D"
  EXPECT_THROW(LensDistortion::fromName("plumb_bob", {0.1}), Error);
  const auto ok = LensDistortion::fromName("equidistant", {0.1, 0, 0, 0});
  EXPECT_EQ(ok.model, Model::kEquidistant);
}

}  // namespace
}  // namespace carve::geometry
