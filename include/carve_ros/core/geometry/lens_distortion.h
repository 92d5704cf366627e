#pragma once

#include <string>
#include <vector>

#include <Eigen/Core>

namespace carve::geometry {

// A lens distortion model as sensor_msgs/CameraInfo names it, acting on normalised image
// coordinates (x, y) = (X / Z, Y / Z) of the camera optical frame. The conventions are OpenCV's
// (and so image_geometry's / image_proc's):
//   "plumb_bob"           D = k1 k2 p1 p2 [k3]      (cv::projectPoints with 4 or 5 coefficients)
//   "rational_polynomial" D = k1 k2 p1 p2 k3 k4 k5 k6  (cv::projectPoints with 8)
//   "equidistant"         D = k1 k2 k3 k4           (cv::fisheye::distortPoints, theta = atan r)
// Model::kNone (no coefficients) is the identity. A pixel is (fx x_d + cx, fy y_d + cy).
struct LensDistortion {
  enum class Model { kNone, kPlumbBob, kRationalPolynomial, kEquidistant };

  static constexpr double kInverseTolerance = 1e-9;  // undistortNormalised's residual bound

  Model model = Model::kNone;
  std::vector<double> coefficients;  // in the CameraInfo D order above

  // Empty = usable, else names the model, the expected coefficient count and what came (or the
  // first non-finite coefficient).
  std::string validate() const;

  // True for kNone and for plumb_bob / rational_polynomial with every coefficient 0 (an
  // equidistant lens is never the identity: its r_d = atan r even with D = 0).
  bool isIdentity() const;

  // Undistorted -> distorted normalised coordinates. For kEquidistant, points with z <= 0 have
  // no normalised coordinates; any (x, y) is accepted (theta < pi / 2).
  Eigen::Vector2d distortNormalised(const Eigen::Vector2d& xy) const;

  // The inverse of distortNormalised. plumb_bob / rational_polynomial: Newton's method on the
  // 2x2 system with the analytic Jacobian and step halving, started at the distorted point;
  // equidistant: Newton on theta_d(theta) (1-D), then r = tan theta. Wherever the model is
  // invertible (its radial map increasing: every calibrated lens inside its image) this
  // converges in a few iterations to |distortNormalised(result) - xy_d| < 1e-12 (1e-9 px at
  // f = 1000 px). Where it cannot (xy_d outside the model's image, e.g. beyond the fold of a
  // strong barrel) *residual tells: it is set to the final |distortNormalised(result) - xy_d|
  // when given; compare it with kInverseTolerance.
  Eigen::Vector2d undistortNormalised(const Eigen::Vector2d& xy_distorted,
                                      double* residual = nullptr) const;

  // Throws carve::Error unless validate() is empty (names `what`, e.g. "camera_info D").
  void check(const std::string& what) const;

  // "none", "plumb_bob", "rational_polynomial", "equidistant".
  static const char* modelName(Model model);
  // Throws carve::Error naming the valid models for an unknown name.
  static Model modelFromName(const std::string& name);
  // modelFromName + coefficients, checked (throws carve::Error as check()).
  static LensDistortion fromName(const std::string& name, std::vector<double> coefficients);
  static const char* validModelNames();  // "none, plumb_bob, rational_polynomial, equidistant"
};

}  // namespace carve::geometry
