#include "carve_ros/core/geometry/depth_consistency.h"

#include <cmath>
#include <limits>
#include <random>
#include <vector>

#include <gtest/gtest.h>

#include "carve_ros/core/geometry/rotation.h"

namespace carve::geometry {
namespace {

#if defined(CARVE_HAVE_AVX2_PATH)
// agrees8()'s lanes as 0 / -1 (a helper compiled for AVX2, called only where the CPU has it).
__attribute__((target("avx2"))) void agrees8Lanes(const DepthPointCheck& check, int u, float y,
                                                  const float* d, const float* b,
                                                  std::int32_t* lanes) {
  _mm256_storeu_si256(reinterpret_cast<__m256i*>(lanes),
                      _mm256_castps_si256(check.agrees8(u, y, _mm256_loadu_ps(d), b)));
}
#endif

#if defined(__SSE2__)
// The four- and eight-pixel forms must give agrees()'s answer bit for bit, above all at the
// tolerance's edge, where one rounding differently would flip a pixel of the published consistency
// mask.
TEST(DepthPointCheck, FourAndEightPixelFormsEqualThePixelFormAtTheToleranceEdge) {
  const PinholeCamera camera{414.4, 414.4, 259.0, 196.0, 518, 392};
  Eigen::Isometry3d T_W_C = Eigen::Isometry3d::Identity();
  T_W_C.linear() = rotationFromAxisAngle(Eigen::Vector3d(0.3, -0.7, 0.2));
  T_W_C.translation() = Eigen::Vector3d(0.4, -1.1, 2.3);
  DepthConsistencyConfig config;
  const DepthPointCheck check(camera, T_W_C, config);
  std::mt19937 rng(11);
  std::uniform_real_distribution<float> depth(0.2f, 9.0f), unit(-1.0f, 1.0f), edge(0.97f, 1.03f);
  const float kNaN = std::numeric_limits<float>::quiet_NaN();
  const float kInf = std::numeric_limits<float>::infinity();
  int agreeing = 0, disagreeing = 0;
#if defined(CARVE_HAVE_AVX2_PATH)
  const bool avx2 = __builtin_cpu_supports("avx2");
#else
  const bool avx2 = false;
#endif
  for (int trial = 0; trial < 200000; ++trial) {
    const int u = static_cast<int>(rng() % 511), v = static_cast<int>(rng() % 392);
    const float y = check.rowFactor(v);
    float d[8];
    float b[24];
    for (int i = 0; i < 8; ++i) {
      d[i] = depth(rng);
      // The point at this depth, then moved by about the tolerance (5 % of the depth).
      const Eigen::Vector3d p_W = T_W_C * (d[i] * camera.ray(u + i, v));
      Eigen::Vector3f dir(unit(rng), unit(rng), unit(rng));
      dir.normalize();
      const Eigen::Vector3f b_W =
          p_W.cast<float>() +
          dir * (edge(rng) * static_cast<float>(config.max_relative_error) * d[i]);
      for (int c = 0; c < 3; ++c) b[3 * i + c] = b_W[c];
    }
    if (trial % 97 == 0) d[trial % 8] = -d[trial % 8];
    if (trial % 89 == 0) d[trial % 8] = kNaN;
    if (trial % 83 == 0) d[trial % 8] = kInf;
    if (trial % 79 == 0) b[trial % 24] = kNaN;
    std::int32_t lanes[8];
    _mm_storeu_si128(reinterpret_cast<__m128i*>(lanes),
                     _mm_castps_si128(check.agrees4(u, y, _mm_loadu_ps(d), b)));
    _mm_storeu_si128(reinterpret_cast<__m128i*>(lanes + 4),
                     _mm_castps_si128(check.agrees4(u + 4, y, _mm_loadu_ps(d + 4), b + 12)));
    std::int32_t lanes8[8] = {};
#if defined(CARVE_HAVE_AVX2_PATH)
    if (avx2) agrees8Lanes(check, u, y, d, b, lanes8);
#endif
    for (int i = 0; i < 8; ++i) {
      const bool expected =
          check.agrees(u + i, y, d[i], cv::Vec3f(b[3 * i], b[3 * i + 1], b[3 * i + 2]));
      ASSERT_EQ(lanes[i], expected ? -1 : 0) << "pixel " << u + i << "," << v << " depth " << d[i];
      if (avx2) {
        ASSERT_EQ(lanes8[i], lanes[i]) << "8-pixel form, pixel " << u + i << "," << v;
      }
      (expected ? agreeing : disagreeing)++;
    }
  }
  // Both sides of the edge were exercised.
  EXPECT_GT(agreeing, 100000);
  EXPECT_GT(disagreeing, 100000);
}
#endif

}  // namespace
}  // namespace carve::geometry
