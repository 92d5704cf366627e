#include "carve_ros/core/geometry/lens_distortion.h"

#include <cmath>
#include <sstream>

#include <Eigen/LU>

#include "carve_ros/core/common/error.h"

namespace carve::geometry {
namespace {

constexpr int kMaxIterations = 50;
constexpr double kTolerance = 1e-13;  // stop once the residual is below this
constexpr double kHalfPi = 1.57079632679489661923;

double coefficient(const std::vector<double>& d, std::size_t i) {
  return i < d.size() ? d[i] : 0.0;
}

// plumb_bob / rational_polynomial (OpenCV's model with k4..k6 = 0 for plumb_bob): the distorted
// point and, when J is given, its Jacobian d(x_d, y_d) / d(x, y).
Eigen::Vector2d distortRational(const std::vector<double>& d, const Eigen::Vector2d& xy,
                                Eigen::Matrix2d* J) {
  const double k1 = coefficient(d, 0), k2 = coefficient(d, 1), p1 = coefficient(d, 2),
               p2 = coefficient(d, 3), k3 = coefficient(d, 4), k4 = coefficient(d, 5),
               k5 = coefficient(d, 6), k6 = coefficient(d, 7);
  const double x = xy.x(), y = xy.y();
  const double r2 = x * x + y * y, r4 = r2 * r2, r6 = r4 * r2;
  const double num = 1.0 + k1 * r2 + k2 * r4 + k3 * r6;
  const double den = 1.0 + k4 * r2 + k5 * r4 + k6 * r6;
  const double radial = num / den;
  const Eigen::Vector2d out(x * radial + 2.0 * p1 * x * y + p2 * (r2 + 2.0 * x * x),
                            y * radial + p1 * (r2 + 2.0 * y * y) + 2.0 * p2 * x * y);
  if (J) {
    const double dnum = k1 + 2.0 * k2 * r2 + 3.0 * k3 * r4;
    const double dden = k4 + 2.0 * k5 * r2 + 3.0 * k6 * r4;
    const double dradial = (dnum * den - num * dden) / (den * den);  // d radial / d r2
    (*J)(0, 0) = radial + 2.0 * x * x * dradial + 2.0 * p1 * y + 6.0 * p2 * x;
    (*J)(0, 1) = 2.0 * x * y * dradial + 2.0 * p1 * x + 2.0 * p2 * y;
    (*J)(1, 0) = 2.0 * x * y * dradial + 2.0 * p1 * x + 2.0 * p2 * y;
    (*J)(1, 1) = radial + 2.0 * y * y * dradial + 6.0 * p1 * y + 2.0 * p2 * x;
  }
  return out;
}

// theta_d(theta) of the equidistant model and its derivative.
double thetaDistorted(const std::vector<double>& d, double theta, double* derivative) {
  const double k1 = coefficient(d, 0), k2 = coefficient(d, 1), k3 = coefficient(d, 2),
               k4 = coefficient(d, 3);
  const double t2 = theta * theta, t4 = t2 * t2, t6 = t4 * t2, t8 = t4 * t4;
  if (derivative) {
    *derivative = 1.0 + 3.0 * k1 * t2 + 5.0 * k2 * t4 + 7.0 * k3 * t6 + 9.0 * k4 * t8;
  }
  return theta * (1.0 + k1 * t2 + k2 * t4 + k3 * t6 + k4 * t8);
}

std::size_t expectedCount(LensDistortion::Model model, std::size_t given) {
  switch (model) {
    case LensDistortion::Model::kNone:
      return 0;
    case LensDistortion::Model::kPlumbBob:
      return given == 4 ? 4 : 5;
    case LensDistortion::Model::kRationalPolynomial:
      return 8;
    case LensDistortion::Model::kEquidistant:
      return 4;
  }
  return 0;
}

}  // namespace

const char* LensDistortion::modelName(Model model) {
  switch (model) {
    case Model::kNone:
      return "none";
    case Model::kPlumbBob:
      return "plumb_bob";
    case Model::kRationalPolynomial:
      return "rational_polynomial";
    case Model::kEquidistant:
      return "equidistant";
  }
  return "?";
}

const char* LensDistortion::validModelNames() {
  return "none, plumb_bob, rational_polynomial, equidistant";
}

LensDistortion::Model LensDistortion::modelFromName(const std::string& name) {
  for (const Model model :
       {Model::kNone, Model::kPlumbBob, Model::kRationalPolynomial, Model::kEquidistant}) {
    if (name == modelName(model)) return model;
  }
  throw Error("lens distortion model: expected one of " + std::string(validModelNames()) +
              ", got '" + name + "'");
}

LensDistortion LensDistortion::fromName(const std::string& name, std::vector<double> coefficients) {
  LensDistortion distortion{modelFromName(name), std::move(coefficients)};
  distortion.check("lens distortion");
  return distortion;
}

std::string LensDistortion::validate() const {
  std::ostringstream error;
  for (std::size_t i = 0; i < coefficients.size(); ++i) {
    if (!std::isfinite(coefficients[i])) {
      error << "lens distortion '" << modelName(model) << "': coefficient " << i
            << " must be finite, got " << coefficients[i];
      return error.str();
    }
  }
  if (model == Model::kNone) {
    for (const double c : coefficients) {
      if (c != 0.0) {
        error << "lens distortion 'none': expected no (or only zero) coefficients, got "
              << coefficients.size() << " with a non-zero one";
        return error.str();
      }
    }
    return "";
  }
  const std::size_t expected = expectedCount(model, coefficients.size());
  if (coefficients.size() != expected) {
    error << "lens distortion '" << modelName(model) << "': expected "
          << (model == Model::kPlumbBob             ? "5 (k1 k2 p1 p2 k3) or 4"
              : model == Model::kRationalPolynomial ? "8 (k1 k2 p1 p2 k3 k4 k5 k6)"
                                                    : "4 (k1 k2 k3 k4)")
          << " coefficients, got " << coefficients.size();
  }
  return error.str();
}

void LensDistortion::check(const std::string& what) const {
  const std::string error = validate();
  if (!error.empty()) throw Error(what + ": " + error);
}

bool LensDistortion::isIdentity() const {
  if (model == Model::kNone) return true;
  if (model == Model::kEquidistant) return false;
  for (const double c : coefficients) {
    if (c != 0.0) return false;
  }
  return true;
}

Eigen::Vector2d LensDistortion::distortNormalised(const Eigen::Vector2d& xy) const {
  switch (model) {
    case Model::kNone:
      return xy;
    case Model::kPlumbBob:
    case Model::kRationalPolynomial:
      return distortRational(coefficients, xy, nullptr);
    case Model::kEquidistant: {
      const double r = xy.norm();
      if (r < 1e-12) return xy;  // theta_d / r -> 1
      const double theta = std::atan(r);
      return xy * (thetaDistorted(coefficients, theta, nullptr) / r);
    }
  }
  return xy;
}

Eigen::Vector2d LensDistortion::undistortNormalised(const Eigen::Vector2d& xy_distorted,
                                                    double* residual) const {
  if (residual) *residual = 0.0;
  if (model == Model::kNone) return xy_distorted;

  if (model == Model::kEquidistant) {
    const double r_d = xy_distorted.norm();
    if (r_d < 1e-12) return xy_distorted;
    // theta_d(theta) = r_d for theta in [0, pi / 2), from theta = r_d (the lens without D).
    double theta = std::min(r_d, kHalfPi - 1e-6);
    for (int i = 0; i < kMaxIterations; ++i) {
      double slope = 0.0;
      const double error = thetaDistorted(coefficients, theta, &slope) - r_d;
      if (std::abs(error) < kTolerance) break;
      if (!(slope > 1e-12)) break;  // not invertible here
      double next = theta - error / slope;
      if (next < 0.0) next = 0.5 * theta;
      if (next >= kHalfPi) next = 0.5 * (theta + kHalfPi);
      theta = next;
    }
    const Eigen::Vector2d xy = xy_distorted * (std::tan(theta) / r_d);
    if (residual) *residual = (distortNormalised(xy) - xy_distorted).norm();
    return xy;
  }

  // plumb_bob / rational_polynomial: damped Newton on distort(xy) = xy_d.
  Eigen::Vector2d xy = xy_distorted;
  Eigen::Matrix2d J;
  Eigen::Vector2d f = distortRational(coefficients, xy, &J) - xy_distorted;
  double norm = f.norm();
  for (int i = 0; i < kMaxIterations && norm > kTolerance; ++i) {
    const double det = J.determinant();
    if (!(std::abs(det) > 1e-15)) break;
    const Eigen::Vector2d step = J.inverse() * f;
    double scale = 1.0;
    bool improved = false;
    for (int halving = 0; halving < 30; ++halving, scale *= 0.5) {
      const Eigen::Vector2d candidate = xy - scale * step;
      Eigen::Matrix2d J_candidate;
      const Eigen::Vector2d f_candidate =
          distortRational(coefficients, candidate, &J_candidate) - xy_distorted;
      const double candidate_norm = f_candidate.norm();
      if (candidate_norm < norm) {
        xy = candidate;
        f = f_candidate;
        J = J_candidate;
        norm = candidate_norm;
        improved = true;
        break;
      }
    }
    if (!improved) break;
  }
  if (residual) *residual = norm;
  return xy;
}

}  // namespace carve::geometry
