#pragma once

#include <array>
#include <cstdint>
#include <cstring>
#include <vector>

#include <opencv2/core.hpp>

#if defined(__SSE2__)
#include <emmintrin.h>
#endif
#if defined(__GNUC__) && defined(__x86_64__)
#include <immintrin.h>
#define CARVE_REMAP_AVX2 1  // fastRunAvx2(): compiled for AVX2, called where the CPU has it
#endif

namespace carve::stream::internal {

// cv::remap(src, dst, fixed_xy, fixed_a, INTER_LINEAR, BORDER_CONSTANT, border) of a CV_8UC3
// image, bit for bit, for maps where x depends on the column only and y on the row only (a
// resize and crop). It reads per column and per row what cv::remap reads per pixel from the
// maps (6 bytes a pixel), and computes two pixels at a time with SSE2: about half of cv::remap's
// time on a 518x392 output. The weights are OpenCV's fixed-point bilinear table (15 bits,
// INTER_TAB_SIZE 32), rebuilt here by OpenCV's own recipe; the tests hold it to cv::remap on
// every fractional position, border included.
class SeparableBilinearRemap {
 public:
  SeparableBilinearRemap() = default;
  // fixed_xy (CV_16SC2) and fixed_a (CV_16UC1): cv::convertMaps' fixed-point form of the maps,
  // for a source image of src_size. valid() is false when they are not separable. allow_avx2:
  // false keeps to the SSE2 path (tests).
  SeparableBilinearRemap(const cv::Mat& fixed_xy, const cv::Mat& fixed_a, cv::Size src_size,
                         bool allow_avx2 = true)
      : src_size_(src_size) {
#if defined(CARVE_REMAP_AVX2)
    avx2_ = allow_avx2 && __builtin_cpu_supports("avx2");
#else
    (void)allow_avx2;
#endif
    if (fixed_xy.type() != CV_16SC2 || fixed_a.type() != CV_16UC1 ||
        fixed_xy.size() != fixed_a.size() || fixed_xy.empty()) {
      return;
    }
    const int rows = fixed_xy.rows, cols = fixed_xy.cols;
    sx_.resize(cols);
    fx_.resize(cols);
    sy_.resize(rows);
    fy_.resize(rows);
    for (int u = 0; u < cols; ++u) {
      sx_[u] = fixed_xy.at<cv::Vec2s>(0, u)[0];
      fx_[u] = fixed_a.at<std::uint16_t>(0, u) % kTab;
    }
    for (int v = 0; v < rows; ++v) {
      sy_[v] = fixed_xy.at<cv::Vec2s>(v, 0)[1];
      fy_[v] = fixed_a.at<std::uint16_t>(v, 0) / kTab;
    }
    for (int v = 0; v < rows; ++v) {
      for (int u = 0; u < cols; ++u) {
        const cv::Vec2s xy = fixed_xy.at<cv::Vec2s>(v, u);
        if (xy[0] != sx_[u] || xy[1] != sy_[v] ||
            fixed_a.at<std::uint16_t>(v, u) != fy_[v] * kTab + fx_[u]) {
          return;  // not separable
        }
      }
    }
    // The columns whose two taps are inside and can be read 8 bytes at a time (3 sx + 8 <= 3
    // width), as one run; the rest take the per-tap border path. The last column always does:
    // the fast path writes a byte past each pixel pair.
    fast_begin_ = fast_end_ = 0;
    int u = 0;
    while (u < cols - 1 && !fastColumn(u)) ++u;
    fast_begin_ = u;
    while (u < cols - 1 && fastColumn(u)) ++u;
    fast_end_ = u;
    for (; u < cols; ++u) {
      if (fastColumn(u) && u < cols - 1) fast_end_ = fast_begin_ = 0;  // not one run: no fast path
    }
    valid_ = true;
  }

  bool valid() const { return valid_; }
  cv::Size srcSize() const { return src_size_; }

  // dst: CV_8UC3 of the maps' size (written, not reallocated); src: CV_8UC3 of srcSize().
  void apply(const cv::Mat& src, cv::Mat& dst, const cv::Vec3b& border) const {
    const Table& tab = table();
    const int rows = static_cast<int>(sy_.size()), cols = static_cast<int>(sx_.size());
    for (int v = 0; v < rows; ++v) {
      std::uint8_t* d = dst.ptr<std::uint8_t>(v);
      const int sy = sy_[v];
      const int fy = fy_[v];
      const bool row_inside = sy >= 0 && sy + 1 < src_size_.height;
      int u = 0;
      if (row_inside) {
        for (; u < fast_begin_; ++u) borderPixel(src, u, v, border, tab, d + 3 * u);
        fastRun(src.ptr<std::uint8_t>(sy), src.ptr<std::uint8_t>(sy + 1), fy, tab, d);
        u = fast_end_;
      }
      for (; u < cols; ++u) {
        if (row_inside && u >= fast_begin_ && u < fast_end_) continue;
        borderPixel(src, u, v, border, tab, d + 3 * u);
      }
    }
  }

 private:
  static constexpr int kTab = 32;  // cv::INTER_TAB_SIZE
  struct Table {
    std::array<std::array<std::int16_t, 4>, kTab * kTab> w;  // (y frac, x frac) -> 4 taps
    // The same as (w0, w1) and (w2, w3) pairs of 16-bit lanes, for _mm_madd_epi16.
    std::array<std::int32_t, kTab * kTab> w01, w23;
  };

  // OpenCV's initInterTab2D(INTER_LINEAR, fixpt = true), including where its rounding fix-up
  // lands: for a 2x2 kernel it looks at taps 3..6 of the entry, i.e. into the next one (still
  // zero while the table is built, overwritten later).
  static const Table& table() {
    static const Table kTable = [] {
      std::vector<std::int16_t> itab(kTab * kTab * 4 + 4, 0);
      float coeffs[2 * kTab];
      const float scale = 1.f / kTab;
      for (int i = 0; i < kTab; ++i) {
        coeffs[2 * i] = 1.f - i * scale;
        coeffs[2 * i + 1] = i * scale;
      }
      std::int16_t* t = itab.data();
      for (int i = 0; i < kTab; ++i) {
        for (int j = 0; j < kTab; ++j, t += 4) {
          int isum = 0;
          for (int k1 = 0; k1 < 2; ++k1) {
            for (int k2 = 0; k2 < 2; ++k2) {
              t[k1 * 2 + k2] =
                  cv::saturate_cast<std::int16_t>(coeffs[i * 2 + k1] * coeffs[j * 2 + k2] * 32768);
              isum += t[k1 * 2 + k2];
            }
          }
          if (isum != 32768) {
            const int diff = isum - 32768;
            int mk = 3, Mk = 3;
            for (int k1 = 1; k1 < 3; ++k1) {
              for (int k2 = 1; k2 < 3; ++k2) {
                const int k = k1 * 2 + k2;
                if (t[k] < t[mk]) {
                  mk = k;
                } else if (t[k] > t[Mk]) {
                  Mk = k;
                }
              }
            }
            if (diff < 0) {
              t[Mk] = static_cast<std::int16_t>(t[Mk] - diff);
            } else {
              t[mk] = static_cast<std::int16_t>(t[mk] - diff);
            }
          }
        }
      }
      Table table;
      for (int a = 0; a < kTab * kTab; ++a) {
        for (int k = 0; k < 4; ++k) table.w[a][k] = itab[a * 4 + k];
        const auto pair = [](std::int16_t lo, std::int16_t hi) {
          return static_cast<std::int32_t>(static_cast<std::uint16_t>(lo) |
                                           (static_cast<std::uint32_t>(hi) << 16));
        };
        table.w01[a] = pair(table.w[a][0], table.w[a][1]);
        table.w23[a] = pair(table.w[a][2], table.w[a][3]);
      }
      return table;
    }();
    return kTable;
  }

  bool fastColumn(int u) const { return sx_[u] >= 0 && 3 * sx_[u] + 8 <= 3 * src_size_.width; }

  // One output pixel as cv::remap computes it where taps may fall outside (the border value
  // stands in for them).
  void borderPixel(const cv::Mat& src, int u, int v, const cv::Vec3b& border, const Table& tab,
                   std::uint8_t* out) const {
    const std::array<std::int16_t, 4>& w = tab.w[fy_[v] * kTab + fx_[u]];
    const auto tap = [&](int x, int y) -> const std::uint8_t* {
      return x >= 0 && y >= 0 && x < src_size_.width && y < src_size_.height
                 ? src.ptr<std::uint8_t>(y) + 3 * x
                 : border.val;
    };
    const std::uint8_t* p0 = tap(sx_[u], sy_[v]);
    const std::uint8_t* p1 = tap(sx_[u] + 1, sy_[v]);
    const std::uint8_t* p2 = tap(sx_[u], sy_[v] + 1);
    const std::uint8_t* p3 = tap(sx_[u] + 1, sy_[v] + 1);
    for (int c = 0; c < 3; ++c) {
      const int sum = p0[c] * w[0] + p1[c] * w[1] + p2[c] * w[2] + p3[c] * w[3];
      out[c] = cv::saturate_cast<std::uint8_t>((sum + (1 << 14)) >> 15);
    }
  }

  // Columns [fast_begin_, fast_end_) of one row whose taps are all inside: rows s0 and s1.
  void fastRun(const std::uint8_t* s0, const std::uint8_t* s1, int fy, const Table& tab,
               std::uint8_t* d) const {
    int u = fast_begin_;
#if defined(CARVE_REMAP_AVX2)
    if (avx2_) u = fastRunAvx2(s0, s1, fy, tab, d);
#endif
#if defined(__SSE2__)
    const __m128i zero = _mm_setzero_si128(), half = _mm_set1_epi32(1 << 14);
    // Row-tap pairs (p00, p01) and (p10, p11) per channel times (w0, w1) and (w2, w3).
    const std::int32_t* w01_row = &tab.w01[fy * kTab];
    const std::int32_t* w23_row = &tab.w23[fy * kTab];
    const auto pixel = [&](int x) {
      const int sx = 3 * sx_[x];
      const __m128i r0 =
          _mm_unpacklo_epi8(_mm_loadl_epi64(reinterpret_cast<const __m128i*>(s0 + sx)), zero);
      const __m128i r1 =
          _mm_unpacklo_epi8(_mm_loadl_epi64(reinterpret_cast<const __m128i*>(s1 + sx)), zero);
      const __m128i w01 = _mm_set1_epi32(w01_row[fx_[x]]);
      const __m128i w23 = _mm_set1_epi32(w23_row[fx_[x]]);
      const __m128i sum =
          _mm_add_epi32(_mm_madd_epi16(_mm_unpacklo_epi16(r0, _mm_srli_si128(r0, 6)), w01),
                        _mm_madd_epi16(_mm_unpacklo_epi16(r1, _mm_srli_si128(r1, 6)), w23));
      return _mm_srai_epi32(_mm_add_epi32(sum, half), 15);
    };
    for (; u + 2 <= fast_end_; u += 2) {
      const __m128i words = _mm_packs_epi32(pixel(u), pixel(u + 1));
      const __m128i bytes = _mm_packus_epi16(words, words);
      // Pixel u's 3 bytes (and a spare one that pixel u + 1 overwrites), then pixel u + 1's (and
      // one into pixel u + 2, written later: the run never ends at the last column).
      const std::int32_t a = _mm_cvtsi128_si32(bytes);
      const std::int32_t b = _mm_cvtsi128_si32(_mm_srli_si128(bytes, 4));
      std::memcpy(d + 3 * u, &a, 4);
      std::memcpy(d + 3 * u + 3, &b, 4);
    }
#endif
    for (; u < fast_end_; ++u) {
      const std::array<std::int16_t, 4>& w = tab.w[fy * kTab + fx_[u]];
      const std::uint8_t* p0 = s0 + 3 * sx_[u];
      const std::uint8_t* p2 = s1 + 3 * sx_[u];
      for (int c = 0; c < 3; ++c) {
        const int sum = p0[c] * w[0] + p0[c + 3] * w[1] + p2[c] * w[2] + p2[c + 3] * w[3];
        d[3 * u + c] = cv::saturate_cast<std::uint8_t>((sum + (1 << 14)) >> 15);
      }
    }
  }

#if defined(CARVE_REMAP_AVX2)
  // Pixels x0 and x1 as two 128-bit lanes of the SSE2 path's pixel() (the same integers).
  __attribute__((target("avx2"))) static __m256i pairAvx2(const std::uint8_t* s0,
                                                          const std::uint8_t* s1, int sx0, int sx1,
                                                          std::int32_t w01_0, std::int32_t w01_1,
                                                          std::int32_t w23_0, std::int32_t w23_1) {
    const __m128i a = _mm_castpd_si128(
        _mm_loadh_pd(_mm_castsi128_pd(_mm_loadl_epi64(reinterpret_cast<const __m128i*>(s0 + sx0))),
                     reinterpret_cast<const double*>(s0 + sx1)));
    const __m128i b = _mm_castpd_si128(
        _mm_loadh_pd(_mm_castsi128_pd(_mm_loadl_epi64(reinterpret_cast<const __m128i*>(s1 + sx0))),
                     reinterpret_cast<const double*>(s1 + sx1)));
    const __m256i r0 = _mm256_cvtepu8_epi16(a), r1 = _mm256_cvtepu8_epi16(b);
    const __m256i w01 = _mm256_inserti128_si256(_mm256_castsi128_si256(_mm_set1_epi32(w01_0)),
                                                _mm_set1_epi32(w01_1), 1);
    const __m256i w23 = _mm256_inserti128_si256(_mm256_castsi128_si256(_mm_set1_epi32(w23_0)),
                                                _mm_set1_epi32(w23_1), 1);
    const __m256i sum = _mm256_add_epi32(
        _mm256_madd_epi16(_mm256_unpacklo_epi16(r0, _mm256_srli_si256(r0, 6)), w01),
        _mm256_madd_epi16(_mm256_unpacklo_epi16(r1, _mm256_srli_si256(r1, 6)), w23));
    return _mm256_srai_epi32(_mm256_add_epi32(sum, _mm256_set1_epi32(1 << 14)), 15);
  }

  // fastRun() four pixels at a time with AVX2; returns the first pixel left.
  __attribute__((target("avx2"))) int fastRunAvx2(const std::uint8_t* s0, const std::uint8_t* s1,
                                                  int fy, const Table& tab, std::uint8_t* d) const {
    const std::int32_t* w01 = &tab.w01[fy * kTab];
    const std::int32_t* w23 = &tab.w23[fy * kTab];
    int u = fast_begin_;
    for (; u + 4 <= fast_end_; u += 4) {
      const int* sx = &sx_[u];
      const int* fx = &fx_[u];
      const __m256i p01 = pairAvx2(s0, s1, 3 * sx[0], 3 * sx[1], w01[fx[0]], w01[fx[1]], w23[fx[0]],
                                   w23[fx[1]]);  // lanes: pixel u, u + 1
      const __m256i p23 = pairAvx2(s0, s1, 3 * sx[2], 3 * sx[3], w01[fx[2]], w01[fx[3]], w23[fx[2]],
                                   w23[fx[3]]);  // lanes: pixel u + 2, u + 3
      // Packing is per lane: bytes of [u, u + 2] and of [u + 1, u + 3], 4 each (3 and a spare
      // that the next pixel overwrites).
      const __m256i words = _mm256_packs_epi32(p01, p23);
      const __m256i bytes = _mm256_packus_epi16(words, words);
      const __m128i lo = _mm256_castsi256_si128(bytes), hi = _mm256_extracti128_si256(bytes, 1);
      const std::int32_t px[4] = {_mm_cvtsi128_si32(lo), _mm_cvtsi128_si32(hi),
                                  _mm_cvtsi128_si32(_mm_srli_si128(lo, 4)),
                                  _mm_cvtsi128_si32(_mm_srli_si128(hi, 4))};
      for (int i = 0; i < 4; ++i) std::memcpy(d + 3 * (u + i), &px[i], 4);
    }
    return u;
  }

  bool avx2_ = false;
#endif

  bool valid_ = false;
  cv::Size src_size_;
  std::vector<int> sx_, fx_, sy_, fy_;
  int fast_begin_ = 0, fast_end_ = 0;
};

}  // namespace carve::stream::internal
