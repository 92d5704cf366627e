#include "carve_ros/core/loop/keyframe_descriptor.h"

#include <algorithm>
#include <cmath>
#include <numeric>

#include <opencv2/imgproc.hpp>

#include "carve_ros/core/common/error.h"

namespace carve::loop {

namespace {

constexpr int kPyramidCells = 1 + 4 + 16;  // levels 1x1, 2x2, 4x4

cv::Mat toGrey(const cv::Mat& image, const char* what) {
  if (image.empty()) throw Error(std::string(what) + ": expected an image, got an empty one");
  if (image.type() == CV_8UC1) return image;
  if (image.type() != CV_8UC3) {
    throw Error(std::string(what) + ": expected a CV_8UC3 RGB or CV_8UC1 image, got type " +
                std::to_string(image.type()) + " with " + std::to_string(image.channels()) +
                " channels");
  }
  cv::Mat grey;
  cv::cvtColor(image, grey, cv::COLOR_RGB2GRAY);
  return grey;
}

}  // namespace

std::string KeyframeDescriptorConfig::validate() const {
  std::string out;
  if (thumbnail_width < 8 || thumbnail_height < 8) {
    out += "thumbnail_width/height must be >= 8 (4x4 cells of 2 px), got " +
           std::to_string(thumbnail_width) + "x" + std::to_string(thumbnail_height) + "; ";
  }
  if (orientation_bins < 2 || orientation_bins > 64) {
    out += "orientation_bins must be in [2, 64], got " + std::to_string(orientation_bins) + "; ";
  }
  if (!(blur_sigma_px >= 0.0) || !std::isfinite(blur_sigma_px)) {
    out += "blur_sigma_px must be >= 0, got " + std::to_string(blur_sigma_px) + "; ";
  }
  if (feature_width < 64) {
    out += "feature_width must be >= 64, got " + std::to_string(feature_width) + "; ";
  }
  if (orb_features < 8) {
    out += "orb_features must be >= 8 (the 8-point minimum), got " + std::to_string(orb_features) +
           "; ";
  }
  if (orb_fast_threshold < 1 || orb_fast_threshold > 255) {
    out +=
        "orb_fast_threshold must be in [1, 255], got " + std::to_string(orb_fast_threshold) + "; ";
  }
  return out;
}

int KeyframeDescriptorConfig::globalSize() const { return kPyramidCells * orientation_bins; }

std::size_t KeyframeFeatures::bytes() const {
  return sizeof(*this) + points_px.capacity() * sizeof(cv::Point2f) +
         descriptors.total() * descriptors.elemSize();
}

KeyframeDescriptorExtractor::KeyframeDescriptorExtractor(const KeyframeDescriptorConfig& config)
    : config_(config) {
  if (const std::string why = config_.validate(); !why.empty()) {
    throw Error("KeyframeDescriptorConfig: " + why);
  }
  orb_ = cv::ORB::create(config_.orb_features, 1.2f, 8, 31, 0, 2, cv::ORB::HARRIS_SCORE, 31,
                         config_.orb_fast_threshold);
}

KeyframeDescriptor KeyframeDescriptorExtractor::compute(const cv::Mat& rgb) const {
  const cv::Mat grey = toGrey(rgb, "KeyframeDescriptorExtractor::compute");
  KeyframeDescriptor out;
  out.global = globalDescriptor(grey);
  out.features = features(grey);
  return out;
}

std::vector<float> KeyframeDescriptorExtractor::globalDescriptor(const cv::Mat& grey_in) const {
  const cv::Mat grey = toGrey(grey_in, "KeyframeDescriptorExtractor::globalDescriptor");
  const int w = config_.thumbnail_width;
  const int h = config_.thumbnail_height;
  const int bins = config_.orientation_bins;
  cv::Mat thumb;
  cv::resize(grey, thumb, cv::Size(w, h), 0, 0, cv::INTER_AREA);
  thumb.convertTo(thumb, CV_32F, 1.0 / 255.0);
  if (config_.blur_sigma_px > 0.0) {
    cv::GaussianBlur(thumb, thumb, cv::Size(0, 0), config_.blur_sigma_px);
  }
  cv::Mat gx, gy;
  cv::Sobel(thumb, gx, CV_32F, 1, 0, 3);
  cv::Sobel(thumb, gy, CV_32F, 0, 1, 3);

  // The finest level (4x4 cells) is accumulated per pixel; the coarser ones are its sums.
  std::vector<float> fine(16 * bins, 0.0f);
  const float bin_per_rad = static_cast<float>(bins / (2.0 * CV_PI));
  for (int y = 0; y < h; ++y) {
    const float* rx = gx.ptr<float>(y);
    const float* ry = gy.ptr<float>(y);
    const int cy = std::min(3, y * 4 / h);
    for (int x = 0; x < w; ++x) {
      const float magnitude = std::sqrt(rx[x] * rx[x] + ry[x] * ry[x]);
      if (magnitude <= 0.0f) continue;
      float angle = std::atan2(ry[x], rx[x]);
      if (angle < 0.0f) angle += static_cast<float>(2.0 * CV_PI);
      // Linear interpolation between the two nearest orientation bins.
      const float position = angle * bin_per_rad - 0.5f;
      const int lower = static_cast<int>(std::floor(position));
      const float upper_weight = position - static_cast<float>(lower);
      const int b0 = (lower % bins + bins) % bins;
      const int b1 = (b0 + 1) % bins;
      const int cx = std::min(3, x * 4 / w);
      float* cell = &fine[(cy * 4 + cx) * bins];
      cell[b0] += magnitude * (1.0f - upper_weight);
      cell[b1] += magnitude * upper_weight;
    }
  }
  std::vector<float> out(static_cast<std::size_t>(config_.globalSize()), 0.0f);
  // Layout: [1x1 | 2x2 row-major | 4x4 row-major], each cell `bins` long. The coarse levels are
  // averages (not sums) so that each level weighs the same.
  for (int cy = 0; cy < 4; ++cy) {
    for (int cx = 0; cx < 4; ++cx) {
      const float* cell = &fine[(cy * 4 + cx) * bins];
      float* level0 = &out[0];
      float* level1 = &out[(1 + (cy / 2) * 2 + cx / 2) * bins];
      float* level2 = &out[(5 + cy * 4 + cx) * bins];
      for (int b = 0; b < bins; ++b) {
        level0[b] += cell[b] / 16.0f;
        level1[b] += cell[b] / 4.0f;
        level2[b] = cell[b];
      }
    }
  }
  const float scale = 1.0f / static_cast<float>(w * h / 16);  // per-pixel mean magnitude
  for (float& v : out) v = std::sqrt(v * scale);
  const float mean = std::accumulate(out.begin(), out.end(), 0.0f) / out.size();
  float norm = 0.0f;
  for (float& v : out) {
    v -= mean;
    norm += v * v;
  }
  norm = std::sqrt(norm);
  if (norm > 1e-12f) {
    for (float& v : out) v /= norm;
  }
  return out;  // a featureless (uniform) image gives the zero vector: similarity 0 to anything
}

KeyframeFeatures KeyframeDescriptorExtractor::features(const cv::Mat& grey_in) const {
  const cv::Mat grey = toGrey(grey_in, "KeyframeDescriptorExtractor::features");
  KeyframeFeatures out;
  out.image_width = grey.cols;
  out.image_height = grey.rows;
  cv::Mat small = grey;
  double sx = 1.0, sy = 1.0;  // input px per ORB px
  if (grey.cols > config_.feature_width) {
    const double scale = static_cast<double>(grey.cols) / config_.feature_width;
    const int height = std::max(1, static_cast<int>(std::lround(grey.rows / scale)));
    cv::resize(grey, small, cv::Size(config_.feature_width, height), 0, 0, cv::INTER_AREA);
    sx = static_cast<double>(grey.cols) / small.cols;
    sy = static_cast<double>(grey.rows) / small.rows;
  }
  std::vector<cv::KeyPoint> keypoints;
  orb_->detectAndCompute(small, cv::noArray(), keypoints, out.descriptors);
  out.points_px.reserve(keypoints.size());
  for (const auto& k : keypoints) {
    // Pixel centres at integer coordinates in both images.
    out.points_px.emplace_back(static_cast<float>((k.pt.x + 0.5) * sx - 0.5),
                               static_cast<float>((k.pt.y + 0.5) * sy - 0.5));
  }
  if (out.descriptors.empty()) out.descriptors = cv::Mat(0, 32, CV_8UC1);
  return out;
}

float globalSimilarity(const std::vector<float>& a, const std::vector<float>& b) {
  if (a.size() != b.size()) {
    throw Error("globalSimilarity: expected descriptors of the same length, got " +
                std::to_string(a.size()) + " and " + std::to_string(b.size()));
  }
  return std::inner_product(a.begin(), a.end(), b.begin(), 0.0f);
}

}  // namespace carve::loop
