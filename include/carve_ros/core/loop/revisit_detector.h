#pragma once

#include <cstddef>
#include <cstdint>
#include <deque>
#include <optional>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include "carve_ros/core/geometry/pinhole_camera.h"
#include "carve_ros/core/loop/keyframe_descriptor.h"

namespace carve::loop {

// How revisits are found among the keyframes seen so far. Precision comes before recall: a wrong
// loop ruins a map, a missed one only leaves drift in, so every threshold errs towards rejecting.
struct RevisitConfig {
  KeyframeDescriptorConfig descriptor;

  // The recent past is not a revisit: a candidate must be at least this many keyframes (added in
  // between, not id difference) AND this much time older than the query.
  int min_keyframe_gap = 10;
  double min_time_gap_s = 5.0;

  // Candidate search: the stored keyframes outside the recent past whose global similarity is at
  // least min_similarity, best first; at most max_checks of them are verified geometrically, and
  // at most max_candidates verified ones are returned.
  double min_similarity = 0.25;
  int max_checks = 4;
  int max_candidates = 2;

  // Geometric check: mutual nearest ORB matches passing Lowe's ratio test, then RANSAC on the
  // essential matrix (when a camera is given) or the fundamental matrix.
  double ratio = 0.8;    // best / second-best Hamming distance
  int max_hamming = 64;  // of 256 bits; a match further apart is dropped
  double ransac_threshold_px = 1.5;
  double ransac_confidence = 0.999;
  int min_inliers = 30;           // RANSAC inliers needed to accept
  double min_inlier_ratio = 0.6;  // inliers / ratio-test matches needed to accept
  // With a camera only: the relative rotation recovered from the essential matrix must turn the
  // viewing direction by at most this much (two views of one place from very different angles
  // make a poor loop measurement; the fundamental matrix alone cannot tell).
  double max_view_angle_deg = 25.0;
  // Relative overlap: a revisit must keep at least this fraction of the inliers the query has
  // with its own predecessor keyframe (the same check against the previous keyframe added), i.e.
  // it must overlap about as well as consecutive keyframes do. This is what tells a revisit from
  // a view of the same room half a metre away, which images alone cannot measure; the denser
  // the keyframes, the stricter it is. 0 disables it.
  double min_relative_inliers = 0.9;

  // Memory: global descriptors (4 * 21 * orientation_bins bytes each, 672 B by default) are kept
  // for every keyframe; keypoint sets (~20 KB at 500 features) only for the newest
  // max_feature_sets keyframes (3000: ~60 MB). Older keyframes can no longer be verified, so they
  // are never returned: loops reach back max_feature_sets keyframes at most.
  std::size_t max_feature_sets = 3000;

  std::string validate() const;  // empty = ok, else names the offending field(s)
};

// The outcome of one geometric check between two keyframes' features.
struct GeometricCheck {
  int matches = 0;  // mutual, ratio-test matches
  int inliers = 0;  // RANSAC inliers among them
  double inlier_ratio = 0.0;
  double view_angle_deg = -1.0;  // angle between the viewing directions; -1 without a camera
  bool accepted = false;
};

// A stored keyframe proposed as a revisit of the query keyframe.
struct RevisitCandidate {
  std::int64_t keyframe_id = 0;  // the older keyframe
  std::int64_t stamp_ns = 0;
  double similarity = 0.0;  // global descriptor correlation
  GeometricCheck check;
  double check_time_s = 0.0;  // matching + RANSAC
  int reference_inliers = 0;  // inliers of the query with its predecessor keyframe (0: none)
};

// What one query found: the verified candidates (best similarity first, at most max_candidates)
// and the ones the geometric check turned down.
struct RevisitResult {
  std::vector<RevisitCandidate> accepted;
  std::vector<RevisitCandidate> rejected;
  int eligible = 0;  // stored keyframes outside the recent past with features left
};

// Matches two keyframes' ORB features and checks the epipolar geometry. `camera` (the pinhole
// of both images; rescaled when the images are of another size) selects the essential matrix,
// otherwise the fundamental matrix is estimated. Deterministic (OpenCV's RANSAC seeds its own
// generator).
GeometricCheck checkGeometry(const KeyframeFeatures& query, const KeyframeFeatures& candidate,
                             const RevisitConfig& config,
                             const std::optional<geometry::PinholeCamera>& camera);

// Finds revisits among the keyframes added so far: add() each keyframe in order, detect() for a
// stored keyframe returns its verified revisits. Not thread-safe: one caller at a time.
class RevisitDetector {
 public:
  // camera: the calibration of the keyframe images, if known (essential instead of fundamental
  // matrix). Throws carve::Error on an invalid config or camera.
  explicit RevisitDetector(const RevisitConfig& config,
                           std::optional<geometry::PinholeCamera> camera = std::nullopt);

  // Stores a keyframe's descriptor (rgb: CV_8UC3 RGB, carve::Frame::rgb). Ids must increase
  // strictly and stamps must not decrease; throws carve::Error otherwise or on a bad image.
  void add(std::int64_t keyframe_id, std::int64_t stamp_ns, const cv::Mat& rgb);

  // The revisits of a stored keyframe among those older than the gaps. Throws carve::Error for
  // an id that was never added.
  RevisitResult detect(std::int64_t keyframe_id) const;

  // add() then detect() on it.
  RevisitResult addAndDetect(std::int64_t keyframe_id, std::int64_t stamp_ns, const cv::Mat& rgb);

  std::size_t size() const { return keyframes_.size(); }
  std::size_t memoryBytes() const;  // descriptors and keypoint sets held
  double lastDescriptorTime_s() const { return last_descriptor_time_s_; }
  const RevisitConfig& config() const { return config_; }

 private:
  struct Keyframe {
    std::int64_t id = 0;
    std::int64_t stamp_ns = 0;
    std::vector<float> global;
    std::optional<KeyframeFeatures> features;  // dropped beyond max_feature_sets
  };

  const Keyframe* find(std::int64_t keyframe_id, std::size_t* index) const;

  const RevisitConfig config_;
  const std::optional<geometry::PinholeCamera> camera_;
  KeyframeDescriptorExtractor extractor_;
  std::deque<Keyframe> keyframes_;  // in add() order
  std::size_t feature_sets_ = 0;
  std::size_t first_with_features_ = 0;  // index of the oldest keyframe still holding features
  double last_descriptor_time_s_ = 0.0;
};

}  // namespace carve::loop
