#pragma once

#include <cstddef>
#include <string>
#include <vector>

#include <opencv2/core.hpp>
#include <opencv2/features2d.hpp>

namespace carve::loop {

// What a keyframe is remembered by for revisit detection, computed from its image alone (so it is
// the same whichever engine predicted the geometry).
//
// The global descriptor is a spatial pyramid of gradient orientations (GIST / HOG-like) over a
// small blurred grey thumbnail: levels 1x1, 2x2 and 4x4 cells, `orientation_bins` signed
// orientations each, magnitude weighted, square-rooted (Hellinger), then made zero-mean and unit
// length, so the dot product of two descriptors is their correlation in [-1, 1]. It needs no
// vocabulary or training data, costs well under a millisecond and is deterministic. It is only a
// ranking: every candidate it proposes is verified with the ORB features (RevisitDetector).
struct KeyframeDescriptorConfig {
  int thumbnail_width = 64;    // global descriptor: the grey image resized to this size
  int thumbnail_height = 48;   // (INTER_AREA), whatever the input aspect
  int orientation_bins = 8;    // signed gradient orientations per cell (0..2 pi)
  double blur_sigma_px = 1.0;  // Gaussian blur of the thumbnail before the gradients; 0 = none

  int feature_width = 640;  // ORB runs on the grey image resized to this width (never enlarged)
  int orb_features = 500;   // keypoints kept per keyframe
  int orb_fast_threshold = 20;

  std::string validate() const;  // empty = ok, else names the offending field(s)
  int globalSize() const;        // length of the global descriptor: 21 * orientation_bins
};

// A keyframe's local features for the geometric check: keypoints in the pixels of the image that
// was given (whatever size ORB ran at), and their 32-byte ORB descriptors (one row each).
struct KeyframeFeatures {
  std::vector<cv::Point2f> points_px;
  cv::Mat descriptors;  // points_px.size() x 32, CV_8UC1
  int image_width = 0;
  int image_height = 0;

  std::size_t bytes() const;  // memory held
};

struct KeyframeDescriptor {
  std::vector<float> global;  // KeyframeDescriptorConfig::globalSize() floats, unit length
  KeyframeFeatures features;
};

// Computes KeyframeDescriptors. Stateless after construction (one ORB detector); not
// thread-safe (cv::ORB is not), use one per thread.
class KeyframeDescriptorExtractor {
 public:
  explicit KeyframeDescriptorExtractor(const KeyframeDescriptorConfig& config);

  // rgb: CV_8UC3 in RGB order (carve::Frame::rgb), or CV_8UC1 grey. Throws carve::Error on an
  // empty image or another type.
  KeyframeDescriptor compute(const cv::Mat& rgb) const;

  std::vector<float> globalDescriptor(const cv::Mat& grey) const;  // CV_8UC1
  KeyframeFeatures features(const cv::Mat& grey) const;            // CV_8UC1

  const KeyframeDescriptorConfig& config() const { return config_; }

 private:
  const KeyframeDescriptorConfig config_;
  cv::Ptr<cv::Feature2D> orb_;
};

// Correlation of two global descriptors (their dot product), in [-1, 1]. Throws carve::Error
// when the lengths differ.
float globalSimilarity(const std::vector<float>& a, const std::vector<float>& b);

}  // namespace carve::loop
