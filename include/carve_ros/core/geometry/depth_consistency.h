#pragma once

#include <cstdint>
#include <limits>
#include <string>

#include <Eigen/Geometry>
#include <opencv2/core.hpp>

#if defined(__SSE2__)
#include <emmintrin.h>
#endif
#if defined(__GNUC__) && defined(__x86_64__)
#include <immintrin.h>
#define CARVE_HAVE_AVX2_PATH 1  // agrees8(): compiled for AVX2, called where the CPU has it
#endif

#include "carve_ros/core/geometry/pinhole_camera.h"
#include "carve_ros/core/geometry/unprojection.h"

namespace carve::geometry {

// Run-time form of the paper's L_consis: the depth head (unprojected with the predicted camera)
// and the point head should describe the same surface; pixels where they disagree are suspect.
struct DepthConsistencyConfig {
  double max_relative_error = 0.05;  // || p_depth - p_point || <= this * depth

  std::string validate() const;
};

// The per-pixel test of depthPointConsistency, for loops that do more per pixel (one pass over
// the frame instead of one per output). Throws carve::Error on an invalid config.
class DepthPointCheck {
 public:
  DepthPointCheck(const PinholeCamera& camera, const Eigen::Isometry3d& T_W_C,
                  const DepthConsistencyConfig& config);

  // Row v of the depth (CV_32FC1) and of the world points (CV_32FC3): true where the depth is
  // valid and both heads agree. NaN point-head values never agree.
  bool agrees(int u, float y, float d, const cv::Vec3f& b) const {
    if (!validDepth(d)) return false;
    const Eigen::Vector3f p_C((static_cast<float>(u) - cx_) * fx_inv_ * d, y * d, d);
    const Eigen::Vector3f p_W = R_ * p_C + t_;
    const Eigen::Vector3f diff(p_W.x() - b[0], p_W.y() - b[1], p_W.z() - b[2]);
    const float lim = tol_ * d;
    return diff.squaredNorm() <= lim * lim;
  }
  // The y factor of row v, passed to agrees().
  float rowFactor(int v) const { return (static_cast<float>(v) - cy_) * fy_inv_; }

#if defined(__SSE2__)
  // agrees() for pixels u..u+3 of a row at once: all-ones lanes where it holds. d: their depths,
  // b: their 12 point-head floats (x y z per pixel). The same float operations in the same order
  // as agrees() (Eigen sums a 3-term dot product as a0 + (a1 + a2)), so the lanes equal it bit
  // for bit: no FMA, no reassociation.
  __m128 agrees4(int u, float y, __m128 d, const float* b) const {
    // Point head: x0 y0 z0 x1 | y1 z1 x2 y2 | z2 x3 y3 z3 -> one register per coordinate.
    const __m128 p0 = _mm_loadu_ps(b), p1 = _mm_loadu_ps(b + 4), p2 = _mm_loadu_ps(b + 8);
    const __m128 yz01 = _mm_shuffle_ps(p0, p1, _MM_SHUFFLE(1, 0, 2, 1));
    const __m128 xy23 = _mm_shuffle_ps(p1, p2, _MM_SHUFFLE(2, 1, 3, 2));
    const __m128 bx = _mm_shuffle_ps(p0, xy23, _MM_SHUFFLE(2, 0, 3, 0));
    const __m128 by = _mm_shuffle_ps(yz01, xy23, _MM_SHUFFLE(3, 1, 2, 0));
    const __m128 bz = _mm_shuffle_ps(yz01, p2, _MM_SHUFFLE(3, 0, 3, 1));
    const __m128 uf = _mm_cvtepi32_ps(_mm_add_epi32(_mm_set1_epi32(u), _mm_set_epi32(3, 2, 1, 0)));
    const __m128 x =
        _mm_mul_ps(_mm_mul_ps(_mm_sub_ps(uf, _mm_set1_ps(cx_)), _mm_set1_ps(fx_inv_)), d);
    const __m128 yd = _mm_mul_ps(_mm_set1_ps(y), d);
    const auto row = [&](int i, __m128 t) {
      const __m128 a0 = _mm_mul_ps(_mm_set1_ps(R_(i, 0)), x);
      const __m128 a1 = _mm_mul_ps(_mm_set1_ps(R_(i, 1)), yd);
      const __m128 a2 = _mm_mul_ps(_mm_set1_ps(R_(i, 2)), d);
      return _mm_add_ps(_mm_add_ps(a0, _mm_add_ps(a1, a2)), t);
    };
    const __m128 ex = _mm_sub_ps(row(0, _mm_set1_ps(t_.x())), bx);
    const __m128 ey = _mm_sub_ps(row(1, _mm_set1_ps(t_.y())), by);
    const __m128 ez = _mm_sub_ps(row(2, _mm_set1_ps(t_.z())), bz);
    const __m128 sq =
        _mm_add_ps(_mm_mul_ps(ex, ex), _mm_add_ps(_mm_mul_ps(ey, ey), _mm_mul_ps(ez, ez)));
    const __m128 lim = _mm_mul_ps(_mm_set1_ps(tol_), d);
    return _mm_and_ps(validDepth4(d), _mm_cmple_ps(sq, _mm_mul_ps(lim, lim)));
  }
#if defined(CARVE_HAVE_AVX2_PATH)
  // agrees4() for pixels u..u+7 (b: their 24 floats), with AVX2: only where the CPU has it. Each
  // 128-bit half is agrees4()'s computation (same operations, same order, no FMA).
  __attribute__((target("avx2"))) __m256 agrees8(int u, float y, __m256 d, const float* b) const {
    // (No lambdas here: they would not inherit the target.) Each half: agrees4()'s p0, p1, p2.
    const __m256 p0 =
        _mm256_insertf128_ps(_mm256_castps128_ps256(_mm_loadu_ps(b)), _mm_loadu_ps(b + 12), 1);
    const __m256 p1 =
        _mm256_insertf128_ps(_mm256_castps128_ps256(_mm_loadu_ps(b + 4)), _mm_loadu_ps(b + 16), 1);
    const __m256 p2 =
        _mm256_insertf128_ps(_mm256_castps128_ps256(_mm_loadu_ps(b + 8)), _mm_loadu_ps(b + 20), 1);
    const __m256 yz01 = _mm256_shuffle_ps(p0, p1, _MM_SHUFFLE(1, 0, 2, 1));
    const __m256 xy23 = _mm256_shuffle_ps(p1, p2, _MM_SHUFFLE(2, 1, 3, 2));
    const __m256 bx = _mm256_shuffle_ps(p0, xy23, _MM_SHUFFLE(2, 0, 3, 0));
    const __m256 by = _mm256_shuffle_ps(yz01, xy23, _MM_SHUFFLE(3, 1, 2, 0));
    const __m256 bz = _mm256_shuffle_ps(yz01, p2, _MM_SHUFFLE(3, 0, 3, 1));
    const __m256 uf = _mm256_cvtepi32_ps(
        _mm256_add_epi32(_mm256_set1_epi32(u), _mm256_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7)));
    const __m256 x = _mm256_mul_ps(
        _mm256_mul_ps(_mm256_sub_ps(uf, _mm256_set1_ps(cx_)), _mm256_set1_ps(fx_inv_)), d);
    const __m256 yd = _mm256_mul_ps(_mm256_set1_ps(y), d);
    __m256 e[3];
    const __m256 point[3] = {bx, by, bz};
    for (int i = 0; i < 3; ++i) {
      const __m256 a0 = _mm256_mul_ps(_mm256_set1_ps(R_(i, 0)), x);
      const __m256 a1 = _mm256_mul_ps(_mm256_set1_ps(R_(i, 1)), yd);
      const __m256 a2 = _mm256_mul_ps(_mm256_set1_ps(R_(i, 2)), d);
      const __m256 p =
          _mm256_add_ps(_mm256_add_ps(a0, _mm256_add_ps(a1, a2)), _mm256_set1_ps(t_[i]));
      e[i] = _mm256_sub_ps(p, point[i]);
    }
    const __m256 sq =
        _mm256_add_ps(_mm256_mul_ps(e[0], e[0]),
                      _mm256_add_ps(_mm256_mul_ps(e[1], e[1]), _mm256_mul_ps(e[2], e[2])));
    const __m256 lim = _mm256_mul_ps(_mm256_set1_ps(tol_), d);
    const __m256 valid = _mm256_and_ps(
        _mm256_cmp_ps(d, _mm256_setzero_ps(), _CMP_GT_OQ),
        _mm256_cmp_ps(d, _mm256_set1_ps(std::numeric_limits<float>::infinity()), _CMP_LT_OQ));
    return _mm256_and_ps(valid, _mm256_cmp_ps(sq, _mm256_mul_ps(lim, lim), _CMP_LE_OQ));
  }
#endif
  // validDepth() of four depths: all-ones lanes where valid.
  static __m128 validDepth4(__m128 d) {
    return _mm_and_ps(_mm_cmpgt_ps(d, _mm_setzero_ps()),
                      _mm_cmplt_ps(d, _mm_set1_ps(std::numeric_limits<float>::infinity())));
  }
#endif

 private:
  Eigen::Matrix3f R_;
  Eigen::Vector3f t_;
  float fx_inv_, fy_inv_, cx_, cy_, tol_;
};

// CV_8UC1, 255 where both heads agree (and the depth is valid), 0 elsewhere. depth CV_32FC1,
// world_points CV_32FC3 in frame W (same size), T_W_C the predicted pose. Throws carve::Error on
// mismatched sizes or types.
cv::Mat depthPointConsistency(const cv::Mat& depth, const PinholeCamera& camera,
                              const Eigen::Isometry3d& T_W_C, const cv::Mat& world_points_W,
                              const DepthConsistencyConfig& config);

// Throws carve::Error unless world_points_W is CV_32FC3 of the depth's size.
void checkWorldPoints(const cv::Mat& depth, const cv::Mat& world_points_W);

}  // namespace carve::geometry
