#include "internal/procedural_texture.h"

#include <algorithm>
#include <array>
#include <cmath>

namespace carve::sim::internal {
namespace {

using Colour = Eigen::Vector3f;

std::uint32_t hash2(std::int32_t x, std::int32_t y, std::uint32_t seed) {
  std::uint32_t h = seed * 0x9E3779B9u;
  h ^= static_cast<std::uint32_t>(x) * 0x85EBCA6Bu;
  h = (h << 13) | (h >> 19);
  h ^= static_cast<std::uint32_t>(y) * 0xC2B2AE35u;
  h ^= h >> 16;
  h *= 0x7FEB352Du;
  h ^= h >> 15;
  h *= 0x846CA68Bu;
  h ^= h >> 16;
  return h;
}

float hashUnit(std::int32_t x, std::int32_t y, std::uint32_t seed) {
  return static_cast<float>(hash2(x, y, seed) >> 8) * (1.0f / 16777216.0f);
}

// std::floor is a libm call on baseline x86-64 (no SSE4.1); this is the hot path.
double floorFast(double x) {
  const auto i = static_cast<double>(static_cast<std::int64_t>(x));
  return i > x ? i - 1.0 : i;
}

float clamp01(float x) { return std::min(1.0f, std::max(0.0f, x)); }

float smoothstep(float edge0, float edge1, float x) {
  const float t = clamp01((x - edge0) / (edge1 - edge0));
  return t * t * (3.0f - 2.0f * t);
}

// Weight of a feature of the given wavelength seen through a pixel footprint: 1 when it spans
// many pixels, 0 once it is finer than two (Nyquist).
float bandLimit(double wavelength_m, double footprint_m) {
  return 1.0f - smoothstep(0.2f, 0.5f, static_cast<float>(footprint_m / wavelength_m));
}

// 0 outside, 1 inside, with a one-footprint ramp across the edge (signed distance d_m > 0 inside).
float coverage(double d_m, double footprint_m) {
  const double w = std::max(footprint_m, 1e-5);
  return clamp01(static_cast<float>(0.5 + 0.5 * d_m / w));
}

Colour lerp(const Colour& a, const Colour& b, float t) { return a + (b - a) * t; }

// A bright, saturated colour from a hash in [0, 1) (for dots, stripes, posters): a cosine
// palette, tabulated because it is evaluated per pixel.
Colour palette(float h) {
  static const auto table = [] {
    std::array<Colour, 256> t;
    for (int i = 0; i < 256; ++i) {
      const float x = 6.2831853f * static_cast<float>(i) / 256.0f;
      t[i] = Colour(0.5f + 0.45f * std::cos(x), 0.5f + 0.45f * std::cos(x + 2.0735f),
                    0.5f + 0.45f * std::cos(x + 4.2097f));
    }
    return t;
  }();
  const float wrapped = h - static_cast<float>(floorFast(h));
  return table[static_cast<std::size_t>(wrapped * 256.0f) & 255u];
}

// Distance from (fu, fv) inside a w x h cell to the cell border.
double borderDistance(double fu, double fv, double w, double h) {
  return std::min(std::min(fu, w - fu), std::min(fv, h - fv));
}

Colour floorTiles(const Material& m, double u, double v, double fp) {
  constexpr double kTile = 0.5;
  const double iu = floorFast(u / kTile), iv = floorFast(v / kTile);
  const double d = borderDistance(u - iu * kTile, v - iv * kTile, kTile, kTile) - 0.006;
  const auto i = static_cast<std::int32_t>(iu), j = static_cast<std::int32_t>(iv);
  const bool odd = ((i + j) & 1) != 0;
  Colour tile = odd ? m.colour_a : m.colour_b;
  tile *= 0.8f + 0.4f * hashUnit(i, j, m.seed);
  const float grain = fbm(u, v, 6.0, 5, m.seed + 1, fp);
  tile *= 0.65f + 0.7f * grain;
  const Colour grout(0.22f, 0.21f, 0.2f);
  return lerp(grout, tile, coverage(d, fp));
}

Colour ceilingTiles(const Material& m, double u, double v, double fp) {
  constexpr double kTile = 0.6;
  const double iu = floorFast(u / kTile), iv = floorFast(v / kTile);
  const double fu = u - iu * kTile, fv = v - iv * kTile;
  const double d = borderDistance(fu, fv, kTile, kTile) - 0.012;
  const auto i = static_cast<std::int32_t>(iu), j = static_cast<std::int32_t>(iv);
  Colour tile = m.colour_a * (0.9f + 0.15f * hashUnit(i, j, m.seed));
  tile *= 0.75f + 0.5f * fbm(u, v, 12.0, 4, m.seed + 3, fp);
  // Acoustic holes on a jittered 4 cm grid.
  constexpr double kCell = 0.04;
  const double cu = floorFast(u / kCell), cv = floorFast(v / kCell);
  const auto ci = static_cast<std::int32_t>(cu), cj = static_cast<std::int32_t>(cv);
  const double px = (cu + 0.3 + 0.4 * hashUnit(ci, cj, m.seed + 5)) * kCell;
  const double py = (cv + 0.3 + 0.4 * hashUnit(ci, cj, m.seed + 6)) * kCell;
  const double r = 0.005 + 0.004 * hashUnit(ci, cj, m.seed + 7);
  const double dist = std::sqrt((u - px) * (u - px) + (v - py) * (v - py));
  const float hole = coverage(r - dist, fp) * bandLimit(4.0 * r, fp);
  tile = lerp(tile, tile * 0.35f, hole);
  const Colour frame(0.55f, 0.55f, 0.58f);
  return lerp(frame, tile, coverage(d, fp));
}

Colour bricks(const Material& m, double u, double v, double fp) {
  constexpr double kW = 0.25, kH = 0.085, kMortar = 0.005;
  const double row = floorFast(v / kH);
  const auto r = static_cast<std::int32_t>(row);
  const double shifted = u + ((r & 1) != 0 ? 0.5 * kW : 0.0);
  const double col = floorFast(shifted / kW);
  const auto c = static_cast<std::int32_t>(col);
  const double d = borderDistance(shifted - col * kW, v - row * kH, kW, kH) - kMortar;
  Colour brick = lerp(m.colour_a, m.colour_b, hashUnit(c, r, m.seed));
  brick *= 0.6f + 0.8f * fbm(u, v, 9.0, 5, m.seed + 11, fp);
  const Colour mortar = Colour(0.78f, 0.76f, 0.7f) * (0.8f + 0.4f * fbm(u, v, 30.0, 3, m.seed, fp));
  return lerp(mortar, brick, coverage(d, fp));
}

Colour wallpaper(const Material& m, double u, double v, double fp) {
  constexpr double kStripe = 0.09;
  const double k = floorFast(u / kStripe);
  const auto ki = static_cast<std::int32_t>(k);
  const double fu = u - k * kStripe;
  const float h = hashUnit(ki, 0, m.seed);
  Colour base = lerp(m.colour_a, palette(h), 0.45f);
  base = lerp(base, m.colour_b, 0.35f * static_cast<float>(ki & 1));
  // A diamond motif down the middle of every stripe.
  constexpr double kRepeat = 0.06;
  const double fv = v - floorFast(v / kRepeat) * kRepeat;
  const double diamond =
      0.022 - (std::abs(fu - 0.5 * kStripe) + std::abs(fv - 0.5 * kRepeat) * 0.8);
  const float motif = coverage(diamond, fp) * bandLimit(0.03, fp);
  base = lerp(base, palette(h + 0.5f) * 0.6f, motif);
  const double edge = std::min(fu, kStripe - fu) - 0.002;
  base = lerp(Colour(0.15f, 0.12f, 0.1f), base, coverage(edge, fp) * 0.6f + 0.4f);
  return base * (0.8f + 0.4f * fbm(u, v, 5.0, 5, m.seed + 17, fp));
}

Colour marble(const Material& m, double u, double v, double fp) {
  const Colour gradient = lerp(m.colour_a, m.colour_b, clamp01(static_cast<float>(v / 2.8)));
  const Colour across =
      lerp(gradient, Colour(0.75f, 0.55f, 0.7f), clamp01(static_cast<float>((u + 3.0) / 6.0)));
  const double t = 1.1 * u + 0.5 * v + 2.5 * fbm(u, v, 1.2, 6, m.seed + 23, fp);
  const float vein = std::pow(std::abs(static_cast<float>(std::sin(6.2831853 * t))), 0.35f);
  Colour c = across * (0.45f + 0.55f * vein);
  c *= 0.75f + 0.5f * fbm(u, v, 18.0, 4, m.seed + 29, fp);
  return c;
}

Colour dots(const Material& m, double u, double v, double fp) {
  constexpr double kCell = 0.1;
  const double cu = floorFast(u / kCell), cv = floorFast(v / kCell);
  const auto i = static_cast<std::int32_t>(cu), j = static_cast<std::int32_t>(cv);
  Colour c = m.colour_a * (0.8f + 0.4f * fbm(u, v, 4.0, 5, m.seed + 31, fp));
  if (hashUnit(i, j, m.seed + 37) < 0.8f) {
    const double r = 0.012 + 0.013 * hashUnit(i, j, m.seed + 41);
    const double px = (cu + 0.27 + 0.46 * hashUnit(i, j, m.seed + 43)) * kCell;
    const double py = (cv + 0.27 + 0.46 * hashUnit(i, j, m.seed + 47)) * kCell;
    const float inside = coverage(r - std::sqrt((u - px) * (u - px) + (v - py) * (v - py)), fp);
    c = lerp(c, palette(hashUnit(i, j, m.seed + 53)) * 0.9f, inside);
  }
  return c;
}

Colour cardboard(const Material& m, double u, double v, double fp) {
  Colour c = m.colour_a * (0.7f + 0.6f * fbm(u, v, 7.0, 6, m.seed + 59, fp));
  // Packing tape around the middle and a printed barcode near one corner.
  const double tape = 0.03 - std::abs(v - 0.3);
  c = lerp(c, Colour(0.85f, 0.75f, 0.5f) * (0.9f + 0.2f * valueNoise(u * 40, v * 4, m.seed)),
           coverage(tape, fp));
  const double uu = u - floorFast(u / 0.8) * 0.8;
  if (uu > 0.06 && uu < 0.3 && v > 0.42 && v < 0.52) {
    const auto bar = static_cast<std::int32_t>(floorFast(uu / 0.006));
    if (hashUnit(bar, 0, m.seed + 61) < 0.5f) {
      c = lerp(c, Colour(0.05f, 0.05f, 0.05f), bandLimit(0.012, fp) * 0.9f);
    }
  }
  return c;
}

Colour checker(const Material& m, double u, double v, double fp) {
  constexpr double kSquare = 0.05;
  const double iu = floorFast(u / kSquare), iv = floorFast(v / kSquare);
  const double d = std::min(std::min(u - iu * kSquare, (iu + 1) * kSquare - u),
                            std::min(v - iv * kSquare, (iv + 1) * kSquare - v));
  const bool odd = ((static_cast<std::int32_t>(iu) + static_cast<std::int32_t>(iv)) & 1) != 0;
  const Colour mean = 0.5f * (m.colour_a + m.colour_b);
  const Colour sharp = odd ? m.colour_a : m.colour_b;
  const float w = clamp01(static_cast<float>(d / std::max(fp, 1e-5))) * bandLimit(2 * kSquare, fp);
  return lerp(mean, sharp, w) * (0.85f + 0.3f * fbm(u, v, 10.0, 3, m.seed + 67, fp));
}

Colour wood(const Material& m, double u, double v, double fp) {
  const double g = 30.0 * v + 3.0 * fbm(0.4 * u, 2.0 * v, 2.0, 4, m.seed + 71, fp);
  const float rings = 0.5f + 0.5f * static_cast<float>(std::sin(6.2831853 * g));
  const float w = bandLimit(1.0 / 30.0, fp);
  Colour c = lerp(m.colour_a, m.colour_b, 0.5f + w * (rings * rings - 0.5f));
  c *= 0.8f + 0.4f * fbm(u, v, 25.0, 3, m.seed + 73, fp);
  return c;
}

Colour poster(const Material& m, double u, double v, double fp) {
  Colour c(fbm(u, v, 2.5, 6, m.seed + 79, fp), fbm(u, v, 2.5, 6, m.seed + 83, fp),
           fbm(u, v, 2.5, 6, m.seed + 89, fp));
  c = (c - Colour::Constant(0.5f)) * 2.2f + Colour::Constant(0.5f);
  c = c.cwiseMax(0.0f).cwiseMin(1.0f);
  // A thin grid like a printed chart.
  const double gu = u - floorFast(u / 0.1) * 0.1, gv = v - floorFast(v / 0.1) * 0.1;
  const double line = std::min(std::min(gu, 0.1 - gu), std::min(gv, 0.1 - gv)) - 0.002;
  return lerp(m.colour_b, c, 1.0f - (1.0f - coverage(line, fp)) * bandLimit(0.02, fp));
}

Colour stripes(const Material& m, double u, double v, double fp) {
  constexpr double kPeriod = 0.07;
  const double d = u + 0.6 * v;
  const double k = floorFast(d / kPeriod);
  const double f = d - k * kPeriod;
  const auto ki = static_cast<std::int32_t>(k);
  const Colour third = palette(hashUnit(ki, 1, m.seed));
  const Colour sharp = (ki % 3 == 0) ? third : ((ki & 1) != 0 ? m.colour_a : m.colour_b);
  const Colour mean = (m.colour_a + m.colour_b + third) / 3.0f;
  const float w = clamp01(static_cast<float>((std::min(f, kPeriod - f)) / std::max(fp, 1e-5))) *
                  bandLimit(2 * kPeriod, fp);
  return lerp(mean, sharp, w) * (0.8f + 0.4f * fbm(u, v, 8.0, 4, m.seed + 97, fp));
}

}  // namespace

float valueNoise(double x, double y, std::uint32_t seed) {
  const double fx = floorFast(x), fy = floorFast(y);
  const auto ix = static_cast<std::int32_t>(fx), iy = static_cast<std::int32_t>(fy);
  const auto tx = static_cast<float>(x - fx), ty = static_cast<float>(y - fy);
  const float sx = tx * tx * tx * (tx * (tx * 6.0f - 15.0f) + 10.0f);
  const float sy = ty * ty * ty * (ty * (ty * 6.0f - 15.0f) + 10.0f);
  const float a = hashUnit(ix, iy, seed), b = hashUnit(ix + 1, iy, seed);
  const float c = hashUnit(ix, iy + 1, seed), d = hashUnit(ix + 1, iy + 1, seed);
  return (a + (b - a) * sx) + ((c + (d - c) * sx) - (a + (b - a) * sx)) * sy;
}

float fbm(double u_m, double v_m, double base_frequency, int octaves, std::uint32_t seed,
          double footprint_m) {
  float sum = 0.0f, amplitude = 0.5f, total = 0.0f;
  double frequency = base_frequency;
  for (int o = 0; o < octaves; ++o) {
    total += amplitude;  // faded octaves still count, so fading lowers contrast, not the mean
    const float w = bandLimit(1.0 / frequency, footprint_m);
    if (w > 0.0f) {
      // Rotate every other octave so the lattice axes do not line up.
      const bool rotate = (o & 1) != 0;
      const double pu = rotate ? 0.8 * u_m - 0.6 * v_m : u_m;
      const double pv = rotate ? 0.6 * u_m + 0.8 * v_m : v_m;
      sum += amplitude * w *
             (valueNoise(pu * frequency, pv * frequency, seed + 101u * static_cast<unsigned>(o)) -
              0.5f);
    }
    amplitude *= 0.5f;
    frequency *= 2.0;
  }
  return clamp01(0.5f + 1.6f * sum / std::max(total, 1e-6f));
}

Eigen::Vector3f albedo(const Material& material, double u_m, double v_m, double footprint_m) {
  Colour c = Colour::Zero();
  switch (material.pattern) {
    case Pattern::kFloorTiles:
      c = floorTiles(material, u_m, v_m, footprint_m);
      break;
    case Pattern::kCeilingTiles:
      c = ceilingTiles(material, u_m, v_m, footprint_m);
      break;
    case Pattern::kBricks:
      c = bricks(material, u_m, v_m, footprint_m);
      break;
    case Pattern::kWallpaper:
      c = wallpaper(material, u_m, v_m, footprint_m);
      break;
    case Pattern::kMarble:
      c = marble(material, u_m, v_m, footprint_m);
      break;
    case Pattern::kDots:
      c = dots(material, u_m, v_m, footprint_m);
      break;
    case Pattern::kCardboard:
      c = cardboard(material, u_m, v_m, footprint_m);
      break;
    case Pattern::kChecker:
      c = checker(material, u_m, v_m, footprint_m);
      break;
    case Pattern::kWood:
      c = wood(material, u_m, v_m, footprint_m);
      break;
    case Pattern::kPoster:
      c = poster(material, u_m, v_m, footprint_m);
      break;
    case Pattern::kStripes:
      c = stripes(material, u_m, v_m, footprint_m);
      break;
  }
  return c.cwiseMax(0.0f).cwiseMin(1.0f);
}

}  // namespace carve::sim::internal
