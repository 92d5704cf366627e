// The proof for the built-in scene: the rendered depth, poses and intrinsics agree.
// Warping view A into view B with depth_A, T_W_A, T_W_B and K lands every non-occluded pixel
// where B shows the same surface point, within a pixel, on textured surfaces.
#include <algorithm>
#include <cmath>
#include <vector>

#include <gtest/gtest.h>
#include <Eigen/Eigenvalues>

#include "carve_ros/core/sim/sim_dataset.h"
#include "carve_ros/core/sim/sim_scene.h"

namespace carve::sim {
namespace {

struct View {
  cv::Mat rgb;
  cv::Mat depth_m;
  Eigen::Isometry3d T_W_C;
  geometry::PinholeCamera camera;
};

View view(const dataset::Dataset& data, std::size_t index) {
  const Frame f = data.frame(index);
  return {f.rgb, f.ground_truth.depth_m, *f.ground_truth.T_W_C, *f.ground_truth.camera};
}

float bilinear(const cv::Mat& image, double u, double v) {
  const int u0 = static_cast<int>(std::floor(u)), v0 = static_cast<int>(std::floor(v));
  const float a = static_cast<float>(u - u0), b = static_cast<float>(v - v0);
  const auto at = [&](int y, int x) { return image.at<float>(y, x); };
  return (1 - b) * ((1 - a) * at(v0, u0) + a * at(v0, u0 + 1)) +
         b * ((1 - a) * at(v0 + 1, u0) + a * at(v0 + 1, u0 + 1));
}

Eigen::Vector3f bilinearRgb(const cv::Mat& rgb, double u, double v) {
  const int u0 = static_cast<int>(std::floor(u)), v0 = static_cast<int>(std::floor(v));
  const float a = static_cast<float>(u - u0), b = static_cast<float>(v - v0);
  const auto at = [&](int y, int x) {
    const cv::Vec3b p = rgb.at<cv::Vec3b>(y, x);
    return Eigen::Vector3f(p[0], p[1], p[2]);
  };
  return (1 - b) * ((1 - a) * at(v0, u0) + a * at(v0, u0 + 1)) +
         b * ((1 - a) * at(v0 + 1, u0) + a * at(v0 + 1, u0 + 1));
}

Eigen::Vector3f rgbAt(const cv::Mat& rgb, int u, int v) {
  const cv::Vec3b p = rgb.at<cv::Vec3b>(v, u);
  return Eigen::Vector3f(p[0], p[1], p[2]);
}

// No depth discontinuity within r pixels of (u, v).
bool smoothDepth(const cv::Mat& depth, int u, int v, int r) {
  if (u < r || v < r || u >= depth.cols - r || v >= depth.rows - r) return false;
  const float centre = depth.at<float>(v, u);
  for (int y = v - r; y <= v + r; ++y) {
    for (int x = u - r; x <= u + r; ++x) {
      const float d = depth.at<float>(y, x);
      if (!std::isfinite(d) || std::abs(d - centre) > 0.02f * centre * r) return false;
    }
  }
  return std::isfinite(centre);
}

// Where pixel (u, v) of A lands in B, and its depth there; false if it leaves B's image
// (with a margin) or B sees something else in front of it.
bool warp(const View& a, const View& b, int u, int v, Eigen::Vector2d* p_B, double* z_B) {
  const float d = a.depth_m.at<float>(v, u);
  if (!std::isfinite(d)) return false;
  const Eigen::Vector3d X_B = b.T_W_C.inverse() * (a.T_W_C * (d * a.camera.ray(u, v)));
  if (X_B.z() < 0.2) return false;
  *z_B = X_B.z();
  *p_B = Eigen::Vector2d(b.camera.fx * X_B.x() / X_B.z() + b.camera.cx,
                         b.camera.fy * X_B.y() / X_B.z() + b.camera.cy);
  const int margin = 8;
  if (p_B->x() < margin || p_B->y() < margin || p_B->x() > b.camera.width - 1 - margin ||
      p_B->y() > b.camera.height - 1 - margin) {
    return false;
  }
  const int ub = static_cast<int>(std::lround(p_B->x())),
            vb = static_cast<int>(std::lround(p_B->y()));
  if (!smoothDepth(b.depth_m, ub, vb, 1)) return false;
  return std::abs(bilinear(b.depth_m, p_B->x(), p_B->y()) - *z_B) < 0.01 * *z_B;
}

// Central-difference gradient of the grey image (grey levels per pixel).
Eigen::Vector2d grad(const cv::Mat& rgb, int u, int v) {
  const auto grey = [&](int x, int y) { return rgbAt(rgb, x, y).sum() / 3.0; };
  return 0.5 * Eigen::Vector2d(grey(u + 1, v) - grey(u - 1, v), grey(u, v + 1) - grey(u, v - 1));
}

double median(std::vector<double> values) {
  if (values.empty()) return NAN;
  std::nth_element(values.begin(), values.begin() + values.size() / 2, values.end());
  return values[values.size() / 2];
}

struct Pair {
  const char* options;
  std::size_t a, b;
};

class SimReprojection : public ::testing::TestWithParam<Pair> {};

TEST_P(SimReprojection, WarpedDepthLandsOnTheSameSurfacePoint) {
  const auto data = makeSimDataset(GetParam().options);
  const View a = view(*data, GetParam().a), b = view(*data, GetParam().b);
  const SimScene scene;  // the geometry does not depend on the seed
  int visible = 0, exact = 0, inside = 0;
  std::vector<double> colour_error, shifted_error;
  for (int v = 2; v < a.camera.height - 2; ++v) {
    for (int u = 2; u < a.camera.width - 2; ++u) {
      if (!smoothDepth(a.depth_m, u, v, 1)) continue;
      Eigen::Vector2d p;
      double z;
      ++inside;
      if (!warp(a, b, u, v, &p, &z)) continue;
      ++visible;
      // Casting B's own ray through the warped position meets the point at depth z.
      const Eigen::Vector3d ray = b.camera.ray(p.x(), p.y());
      const auto hit = scene.raycast(b.T_W_C.translation(), b.T_W_C.linear() * ray);
      exact += hit && std::abs(hit->distance_m / ray.norm() - z) < 1e-4 * z;
      // Photometric agreement on textured pixels, against a one-pixel shift.
      if (grad(a.rgb, u, v).norm() < 6.0) continue;
      const Eigen::Vector3f colour = rgbAt(a.rgb, u, v);
      colour_error.push_back((colour - bilinearRgb(b.rgb, p.x(), p.y())).cwiseAbs().mean());
      double shifted = 0.0;
      for (const auto& [sx, sy] : {std::pair{1, 0}, {-1, 0}, {0, 1}, {0, -1}}) {
        shifted += 0.25 * (colour - bilinearRgb(b.rgb, p.x() + sx, p.y() + sy)).cwiseAbs().mean();
      }
      shifted_error.push_back(shifted);
    }
  }
  RecordProperty("visible_fraction", std::to_string(visible / double(std::max(inside, 1))));
  RecordProperty("exact_fraction", std::to_string(exact / double(std::max(visible, 1))));
  ASSERT_GT(visible, inside / 4) << "the two views should overlap";
  EXPECT_GT(exact, 0.999 * visible);
  ASSERT_GT(colour_error.size(), 1000u);
  const double err = median(colour_error), err_shift = median(shifted_error);
  RecordProperty("median_colour_error", std::to_string(err));
  RecordProperty("median_colour_error_1px_shift", std::to_string(err_shift));
  EXPECT_LT(err, 6.0) << "grey levels";
  EXPECT_LT(err, 0.5 * err_shift) << "a one-pixel misregistration would match as well";
}

TEST_P(SimReprojection, TexturedPatchesAlignWithinAPixel) {
  const auto data = makeSimDataset(GetParam().options);
  const View a = view(*data, GetParam().a), b = view(*data, GetParam().b);
  constexpr int kRadius = 4;
  std::vector<double> offsets;
  for (int v = 10; v < a.camera.height - 10; v += 9) {
    for (int u = 10; u < a.camera.width - 10; u += 9) {
      if (!smoothDepth(a.depth_m, u, v, kRadius)) continue;
      std::vector<Eigen::Vector2d> where;
      std::vector<Eigen::Vector3f> colour;
      Eigen::Matrix2d structure = Eigen::Matrix2d::Zero();
      bool ok = true;
      for (int dy = -kRadius; dy <= kRadius && ok; ++dy) {
        for (int dx = -kRadius; dx <= kRadius && ok; ++dx) {
          Eigen::Vector2d p;
          double z;
          ok = warp(a, b, u + dx, v + dy, &p, &z);
          where.push_back(p);
          colour.push_back(rgbAt(a.rgb, u + dx, v + dy));
          const Eigen::Vector2d g = grad(a.rgb, u + dx, v + dy);
          structure += g * g.transpose();
        }
      }
      if (!ok) continue;
      // Textured = a gradient in every direction; stripes and edges are ambiguous along them.
      const double n = static_cast<double>(colour.size());
      if (Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d>(structure / n).eigenvalues()[0] < 16.0) {
        continue;
      }
      // Search shifts of the warped patch in B: the best one should be no shift at all.
      double best = 1e30;
      Eigen::Vector2d best_shift = Eigen::Vector2d::Zero();
      for (double sy = -2.0; sy <= 2.0; sy += 0.25) {
        for (double sx = -2.0; sx <= 2.0; sx += 0.25) {
          double ssd = 0.0;
          for (std::size_t i = 0; i < where.size(); ++i) {
            ssd += (colour[i] - bilinearRgb(b.rgb, where[i].x() + sx, where[i].y() + sy))
                       .squaredNorm();
          }
          if (ssd < best) {
            best = ssd;
            best_shift = Eigen::Vector2d(sx, sy);
          }
        }
      }
      offsets.push_back(best_shift.norm());
    }
  }
  ASSERT_GT(offsets.size(), 50u);
  const auto within = [&](double limit) {
    return std::count_if(offsets.begin(), offsets.end(), [&](double o) { return o <= limit; }) /
           static_cast<double>(offsets.size());
  };
  RecordProperty("patches", std::to_string(offsets.size()));
  RecordProperty("within_1px", std::to_string(within(1.0)));
  RecordProperty("within_half_px", std::to_string(within(0.5)));
  RecordProperty("median_offset_px", std::to_string(median(offsets)));
  EXPECT_GE(within(1.0), 0.97) << offsets.size() << " patches";
  EXPECT_GE(within(0.5), 0.85);
  EXPECT_LE(median(offsets), 0.25);
}

TEST_P(SimReprojection, SurfacePointsProjectWhereTheRenderedDepthMatches) {
  const auto data = makeSimDataset(GetParam().options);
  const View b = view(*data, GetParam().b);
  const SimScene scene;
  const Eigen::Isometry3d T_C_W = b.T_W_C.inverse();
  int visible = 0, depth_ok = 0;
  for (const SurfacePoint& s : scene.sampleSurfacePoints(0.1)) {
    const Eigen::Vector3d X = T_C_W * s.point_W;
    if (X.z() < 0.2) continue;
    const double u = b.camera.fx * X.x() / X.z() + b.camera.cx;
    const double v = b.camera.fy * X.y() / X.z() + b.camera.cy;
    if (u < 2 || v < 2 || u > b.camera.width - 3 || v > b.camera.height - 3) continue;
    // Visible: nothing between the camera and the point.
    const Eigen::Vector3d to_point = s.point_W - b.T_W_C.translation();
    const auto hit = scene.raycast(b.T_W_C.translation(), to_point);
    if (!hit || std::abs(hit->distance_m - to_point.norm()) > 1e-3) continue;
    const int ui = static_cast<int>(std::lround(u)), vi = static_cast<int>(std::lround(v));
    if (!smoothDepth(b.depth_m, ui, vi, 1)) continue;
    ++visible;
    depth_ok += std::abs(bilinear(b.depth_m, u, v) - X.z()) < 0.005 * X.z();
  }
  RecordProperty("visible_points", std::to_string(visible));
  RecordProperty("depth_within_half_percent",
                 std::to_string(depth_ok / double(std::max(visible, 1))));
  ASSERT_GT(visible, 200);
  EXPECT_GT(depth_ok, 0.99 * visible);
}

INSTANTIATE_TEST_SUITE_P(
    Views, SimReprojection,
    ::testing::Values(Pair{"width=320,height=240,frames=31", 0, 12},
                      Pair{"width=320,height=240,frames=31,path=lemniscate", 5, 30},
                      Pair{"width=640,height=480,frames=9,speed=1.0,seed=3", 0, 8},
                      Pair{"width=320,height=240,frames=31,supersample=2", 0, 20}));

}  // namespace
}  // namespace carve::sim
