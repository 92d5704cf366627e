#include "../../../src/core/stream/internal/separable_bilinear_remap.h"

#include <cstring>
#include <set>

#include <gtest/gtest.h>

#include <opencv2/imgproc.hpp>

namespace carve::stream::internal {
namespace {

struct Mapping {
  const char* name;
  int src_w, src_h, out_w, out_h;
  double sx, sy, ox, oy;  // source x = (u + ox) / sx, y = (v + oy) / sy
};

// The published RGB must stay cv::remap's bytes: every fractional position (32 x 32), pixels
// whose taps fall partly or wholly outside (pad, zoom), odd sizes.
TEST(SeparableBilinearRemap, EqualsCvRemapBitForBit) {
  const std::vector<Mapping> mappings = {
      {"crop rows, 640x480 -> 518x378", 640, 480, 518, 378, 518.0 / 640, 389.0 / 480, 0.0, 5.5},
      {"the bench's 640x484 -> 518x392", 640, 484, 518, 392, 518.0 / 640, 392.0 / 484, 0.0, 0.0},
      {"pad (negative offsets)", 333, 251, 400, 300, 1.1, 1.13, -17.3, -9.6},
      {"zoom past the right and bottom edges", 97, 61, 131, 90, 1.031, 1.017, 3.2, 2.7},
      {"odd sizes, downscale", 1001, 777, 517, 389, 0.5173, 0.5011, 0.25, 0.75},
  };
  cv::RNG rng(21);
  for (const Mapping& m : mappings) {
    SCOPED_TRACE(m.name);
    cv::Mat map_x(m.out_h, m.out_w, CV_32FC1), map_y(m.out_h, m.out_w, CV_32FC1);
    for (int v = 0; v < m.out_h; ++v) {
      for (int u = 0; u < m.out_w; ++u) {
        map_x.at<float>(v, u) = static_cast<float>((u + m.ox) / m.sx);
        map_y.at<float>(v, u) = static_cast<float>((v + m.oy) / m.sy);
      }
    }
    cv::Mat xy, a;
    cv::convertMaps(map_x, map_y, xy, a, CV_16SC2, false);
    // The widest path the CPU has, and the SSE2 one.
    const SeparableBilinearRemap remap(xy, a, cv::Size(m.src_w, m.src_h));
    const SeparableBilinearRemap sse2(xy, a, cv::Size(m.src_w, m.src_h), false);
    ASSERT_TRUE(remap.valid());
    std::set<int> fractions;
    for (int v = 0; v < a.rows; ++v) {
      for (int u = 0; u < a.cols; ++u) fractions.insert(a.at<std::uint16_t>(v, u));
    }
    for (int trial = 0; trial < 4; ++trial) {
      cv::Mat src(m.src_h, m.src_w, CV_8UC3);
      rng.fill(src, cv::RNG::UNIFORM, 0, 256);
      const cv::Vec3b border(255, 255, 255);
      cv::Mat expected, from_float;
      cv::remap(src, expected, xy, a, cv::INTER_LINEAR, cv::BORDER_CONSTANT,
                cv::Scalar(255, 255, 255));
      cv::remap(src, from_float, map_x, map_y, cv::INTER_LINEAR, cv::BORDER_CONSTANT,
                cv::Scalar(255, 255, 255));
      for (const SeparableBilinearRemap* r : {&remap, &sse2}) {
        cv::Mat out(m.out_h, m.out_w, CV_8UC3, cv::Scalar(1, 2, 3));
        r->apply(src, out, border);
        int differing = 0;
        for (int v = 0; v < out.rows; ++v) {
          differing += std::memcmp(out.ptr(v), expected.ptr(v), 3 * out.cols) != 0 ? 1 : 0;
        }
        EXPECT_EQ(differing, 0) << "rows differ" << (r == &sse2 ? " (SSE2 path)" : "");
      }
      EXPECT_EQ(cv::norm(expected, from_float, cv::NORM_INF), 0.0);  // what the builder replaced
    }
    if (std::string(m.name).rfind("odd", 0) == 0) {
      EXPECT_EQ(fractions.size(), 32u * 32u);  // every weight of the table used
    }
  }
}

TEST(SeparableBilinearRemap, RefusesMapsThatAreNotSeparable) {
  cv::Mat map_x(20, 30, CV_32FC1), map_y(20, 30, CV_32FC1);
  for (int v = 0; v < 20; ++v) {
    for (int u = 0; u < 30; ++u) {
      map_x.at<float>(v, u) = 0.7f * u + 0.1f * v;  // a rotation-like shear
      map_y.at<float>(v, u) = 0.7f * v;
    }
  }
  cv::Mat xy, a;
  cv::convertMaps(map_x, map_y, xy, a, CV_16SC2, false);
  EXPECT_FALSE(SeparableBilinearRemap(xy, a, cv::Size(30, 20)).valid());
}

}  // namespace
}  // namespace carve::stream::internal
