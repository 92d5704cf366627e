#pragma once

#include <algorithm>
#include <cstddef>
#include <cstdint>
#include <limits>
#include <optional>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <opencv2/core.hpp>

#include "carve_ros/core/geometry/pinhole_camera.h"

namespace carve::geometry {

// A depth is valid when finite and > 0 (NaN, 0 and negatives mark holes).
inline bool validDepth(float d) { return d > 0.0f && d < std::numeric_limits<float>::infinity(); }

// The pinhole maths of every unprojection, computed once per image size instead of two divisions
// per pixel: the ray through pixel (u, v) is (x[u], y[v], 1) with x[u] = (u - cx) / fx and
// y[v] = (v - cy) / fy in double, exactly PinholeCamera::ray's values, and the camera-frame point
// at depth z is z times that ray (exactly unprojectPixel's values).
struct PixelRays {
  std::vector<double> x;  // one per column
  std::vector<double> y;  // one per row

  PixelRays() = default;
  // For the camera's own size.
  explicit PixelRays(const PinholeCamera& camera)
      : PixelRays(camera, camera.width, camera.height) {}
  // For an image of width x height pixels seen with the camera's intrinsics (sizes < 0 give 0).
  // Inline (header-only, as forEachValidPixel) so that a user links nothing more.
  PixelRays(const PinholeCamera& camera, int width, int height)
      : x(static_cast<std::size_t>(std::max(width, 0))),
        y(static_cast<std::size_t>(std::max(height, 0))) {
    // PinholeCamera::ray's own expressions, so every unprojection gives the same doubles.
    for (std::size_t u = 0; u < x.size(); ++u) x[u] = camera.ray(static_cast<double>(u), 0.0).x();
    for (std::size_t v = 0; v < y.size(); ++v) y[v] = camera.ray(0.0, static_cast<double>(v)).y();
  }

  int width() const { return static_cast<int>(x.size()); }
  int height() const { return static_cast<int>(y.size()); }
  Eigen::Vector3d ray(int u, int v) const { return Eigen::Vector3d(x[u], y[v], 1.0); }
  Eigen::Vector3d point(int u, int v, double z) const {
    return Eigen::Vector3d(z * x[u], z * y[v], z);
  }
};

// Calls fn(u, v, z_m) for every `stride`-th pixel of every `stride`-th row (from 0, row-major)
// whose depth is valid: CV_32FC1 metres (validDepth), or CV_16UC1 millimetres (0 and 65535
// invalid; z_m = 0.001f * raw). The pixel's point is rays.point(u, v, z_m) for the PixelRays of
// the depth's size. Rows are read through row pointers. The caller checks the depth's type (any
// other is skipped as if it had no valid pixel) and that stride >= 1.
template <typename Fn>
void forEachValidPixel(const cv::Mat& depth, int stride, Fn&& fn) {
  if (stride < 1) return;
  // i + stride, or n once that would reach or pass n (no int overflow for any stride).
  const auto next = [stride](int i, int n) { return stride < n - i ? i + stride : n; };
  if (depth.type() == CV_32FC1) {
    for (int v = 0; v < depth.rows; v = next(v, depth.rows)) {
      const float* row = depth.ptr<float>(v);
      for (int u = 0; u < depth.cols; u = next(u, depth.cols)) {
        if (validDepth(row[u])) fn(u, v, row[u]);
      }
    }
  } else if (depth.type() == CV_16UC1) {
    for (int v = 0; v < depth.rows; v = next(v, depth.rows)) {
      const std::uint16_t* row = depth.ptr<std::uint16_t>(v);
      for (int u = 0; u < depth.cols; u = next(u, depth.cols)) {
        const std::uint16_t raw = row[u];
        if (raw != 0 && raw != std::numeric_limits<std::uint16_t>::max()) fn(u, v, 0.001f * raw);
      }
    }
  }
}

// The point at pixel (u, v) with depth z, in the camera frame.
Eigen::Vector3d unprojectPixel(const PinholeCamera& camera, double u, double v, double depth);

// Pixel of a camera-frame point; nullopt when behind the camera (z <= 0).
std::optional<Eigen::Vector2d> projectPoint(const PinholeCamera& camera,
                                            const Eigen::Vector3d& p_C);

// Depth map (CV_32FC1, camera.width x camera.height) to points (CV_32FC3) in the camera frame,
// or in frame W when T_W_C is given. Invalid depth gives NaN points. Throws carve::Error when
// the map is not CV_32FC1 or its size differs from the camera's.
cv::Mat unprojectDepth(const cv::Mat& depth, const PinholeCamera& camera);
cv::Mat unprojectDepth(const cv::Mat& depth, const PinholeCamera& camera,
                       const Eigen::Isometry3d& T_W_C);

// Renders world points (CV_32FC3, NaN = none) into a z-buffered depth map of the camera.
cv::Mat renderDepth(const cv::Mat& points_W, const PinholeCamera& camera,
                    const Eigen::Isometry3d& T_W_C);

}  // namespace carve::geometry
