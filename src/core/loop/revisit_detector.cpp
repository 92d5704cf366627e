#include "carve_ros/core/loop/revisit_detector.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <sstream>

#include <opencv2/calib3d.hpp>
#include <opencv2/features2d.hpp>

#include "carve_ros/core/common/error.h"

namespace carve::loop {

namespace {

using Clock = std::chrono::steady_clock;

double secondsSince(Clock::time_point start) {
  return std::chrono::duration<double>(Clock::now() - start).count();
}

// Best and second-best Hamming distance of each row of `from` among the rows of `to`.
std::vector<cv::DMatch> bestTwo(const cv::Mat& from, const cv::Mat& to, double ratio,
                                int max_hamming) {
  std::vector<std::vector<cv::DMatch>> knn;
  cv::BFMatcher matcher(cv::NORM_HAMMING);
  matcher.knnMatch(from, to, knn, 2);
  std::vector<cv::DMatch> out(static_cast<std::size_t>(from.rows), cv::DMatch(-1, -1, 1e9f));
  for (const auto& pair : knn) {
    if (pair.empty()) continue;
    const cv::DMatch& best = pair[0];
    if (best.distance > max_hamming) continue;
    if (pair.size() > 1 && best.distance >= ratio * pair[1].distance) continue;
    out[static_cast<std::size_t>(best.queryIdx)] = best;
  }
  return out;
}

bool finiteCamera(const geometry::PinholeCamera& c) {
  return c.valid() && std::isfinite(c.fx) && std::isfinite(c.fy) && std::isfinite(c.cx) &&
         std::isfinite(c.cy);
}

}  // namespace

std::string RevisitConfig::validate() const {
  std::ostringstream out;
  out << descriptor.validate();
  if (min_keyframe_gap < 1)
    out << "min_keyframe_gap must be >= 1, got " << min_keyframe_gap << "; ";
  if (!(min_time_gap_s >= 0.0) || !std::isfinite(min_time_gap_s)) {
    out << "min_time_gap_s must be >= 0, got " << min_time_gap_s << "; ";
  }
  if (!(min_similarity >= -1.0 && min_similarity <= 1.0)) {
    out << "min_similarity must be in [-1, 1], got " << min_similarity << "; ";
  }
  if (max_checks < 1) out << "max_checks must be >= 1, got " << max_checks << "; ";
  if (max_candidates < 1) out << "max_candidates must be >= 1, got " << max_candidates << "; ";
  if (!(ratio > 0.0 && ratio <= 1.0)) out << "ratio must be in (0, 1], got " << ratio << "; ";
  if (max_hamming < 1 || max_hamming > 256) {
    out << "max_hamming must be in [1, 256], got " << max_hamming << "; ";
  }
  if (!(ransac_threshold_px > 0.0) || !std::isfinite(ransac_threshold_px)) {
    out << "ransac_threshold_px must be > 0, got " << ransac_threshold_px << "; ";
  }
  if (!(ransac_confidence > 0.0 && ransac_confidence < 1.0)) {
    out << "ransac_confidence must be in (0, 1), got " << ransac_confidence << "; ";
  }
  if (min_inliers < 8) out << "min_inliers must be >= 8, got " << min_inliers << "; ";
  if (!(min_inlier_ratio >= 0.0 && min_inlier_ratio <= 1.0)) {
    out << "min_inlier_ratio must be in [0, 1], got " << min_inlier_ratio << "; ";
  }
  if (!(max_view_angle_deg > 0.0 && max_view_angle_deg <= 180.0)) {
    out << "max_view_angle_deg must be in (0, 180], got " << max_view_angle_deg << "; ";
  }
  if (!(min_relative_inliers >= 0.0 && min_relative_inliers <= 10.0)) {
    out << "min_relative_inliers must be in [0, 10], got " << min_relative_inliers << "; ";
  }
  if (max_feature_sets < 1) out << "max_feature_sets must be >= 1, got 0; ";
  return out.str();
}

GeometricCheck checkGeometry(const KeyframeFeatures& query, const KeyframeFeatures& candidate,
                             const RevisitConfig& config,
                             const std::optional<geometry::PinholeCamera>& camera) {
  GeometricCheck out;
  if (query.descriptors.rows < 8 || candidate.descriptors.rows < 8) return out;
  // Mutual best matches that pass the ratio test both ways.
  const auto forward =
      bestTwo(query.descriptors, candidate.descriptors, config.ratio, config.max_hamming);
  const auto backward =
      bestTwo(candidate.descriptors, query.descriptors, config.ratio, config.max_hamming);
  std::vector<cv::Point2f> points_q, points_c;
  for (const auto& m : forward) {
    if (m.queryIdx < 0) continue;
    const auto& back = backward[static_cast<std::size_t>(m.trainIdx)];
    if (back.queryIdx < 0 || back.trainIdx != m.queryIdx) continue;
    points_q.push_back(query.points_px[static_cast<std::size_t>(m.queryIdx)]);
    points_c.push_back(candidate.points_px[static_cast<std::size_t>(m.trainIdx)]);
  }
  out.matches = static_cast<int>(points_q.size());
  if (out.matches < std::max(8, config.min_inliers)) return out;

  cv::Mat mask;
  if (camera) {
    // Both images are assumed to share the camera; rescale it to the query image's size.
    const double sx = static_cast<double>(query.image_width) / camera->width;
    const double sy = static_cast<double>(query.image_height) / camera->height;
    const auto c = camera->scaled(sx, sy, query.image_width, query.image_height);
    const cv::Matx33d K(c.fx, 0.0, c.cx, 0.0, c.fy, c.cy, 0.0, 0.0, 1.0);
    cv::Mat E = cv::findEssentialMat(points_q, points_c, K, cv::RANSAC, config.ransac_confidence,
                                     config.ransac_threshold_px, mask);
    if (E.rows < 3 || E.cols != 3 || mask.empty()) return out;  // degenerate: no estimate
    E = E.rowRange(0, 3).clone();  // the 5-point solver may stack several solutions
    // Viewing-direction angle: the optical axis of one camera seen in the other's frame.
    cv::Mat R, t;
    cv::Mat pose_mask = mask.clone();
    cv::recoverPose(E, points_q, points_c, K, R, t, pose_mask);
    const double cos_angle = std::clamp(R.at<double>(2, 2), -1.0, 1.0);
    out.view_angle_deg = std::acos(cos_angle) * 180.0 / CV_PI;
  } else {
    cv::findFundamentalMat(points_q, points_c, cv::FM_RANSAC, config.ransac_threshold_px,
                           config.ransac_confidence, mask);
  }
  out.inliers = mask.empty() ? 0 : cv::countNonZero(mask);
  out.inlier_ratio = static_cast<double>(out.inliers) / out.matches;
  out.accepted = out.inliers >= config.min_inliers && out.inlier_ratio >= config.min_inlier_ratio &&
                 out.view_angle_deg <= config.max_view_angle_deg;
  return out;
}

RevisitDetector::RevisitDetector(const RevisitConfig& config,
                                 std::optional<geometry::PinholeCamera> camera)
    : config_(config), camera_(std::move(camera)), extractor_(config.descriptor) {
  if (const std::string why = config_.validate(); !why.empty()) {
    throw Error("RevisitConfig: " + why);
  }
  if (camera_ && !finiteCamera(*camera_)) {
    std::ostringstream why;
    why << "RevisitDetector: expected a valid camera (fx, fy > 0, a size), got fx " << camera_->fx
        << " fy " << camera_->fy << " size " << camera_->width << "x" << camera_->height;
    throw Error(why.str());
  }
}

void RevisitDetector::add(std::int64_t keyframe_id, std::int64_t stamp_ns, const cv::Mat& rgb) {
  if (!keyframes_.empty()) {
    const Keyframe& last = keyframes_.back();
    if (keyframe_id <= last.id) {
      throw Error("RevisitDetector::add: expected keyframe ids to increase, got " +
                  std::to_string(keyframe_id) + " after " + std::to_string(last.id));
    }
    if (stamp_ns < last.stamp_ns) {
      throw Error("RevisitDetector::add: expected stamps not to decrease, got " +
                  std::to_string(stamp_ns) + " ns after " + std::to_string(last.stamp_ns) +
                  " ns (keyframe " + std::to_string(keyframe_id) + ")");
    }
  }
  const auto start = Clock::now();
  KeyframeDescriptor descriptor = extractor_.compute(rgb);
  last_descriptor_time_s_ = secondsSince(start);
  Keyframe keyframe;
  keyframe.id = keyframe_id;
  keyframe.stamp_ns = stamp_ns;
  keyframe.global = std::move(descriptor.global);
  keyframe.features = std::move(descriptor.features);
  keyframes_.push_back(std::move(keyframe));
  ++feature_sets_;
  while (feature_sets_ > config_.max_feature_sets) {
    keyframes_[first_with_features_].features.reset();
    ++first_with_features_;
    --feature_sets_;
  }
}

const RevisitDetector::Keyframe* RevisitDetector::find(std::int64_t keyframe_id,
                                                       std::size_t* index) const {
  const auto it = std::lower_bound(keyframes_.begin(), keyframes_.end(), keyframe_id,
                                   [](const Keyframe& k, std::int64_t id) { return k.id < id; });
  if (it == keyframes_.end() || it->id != keyframe_id) return nullptr;
  *index = static_cast<std::size_t>(it - keyframes_.begin());
  return &*it;
}

RevisitResult RevisitDetector::detect(std::int64_t keyframe_id) const {
  std::size_t query_index = 0;
  const Keyframe* query = find(keyframe_id, &query_index);
  if (query == nullptr) {
    throw Error("RevisitDetector::detect: keyframe " + std::to_string(keyframe_id) +
                " was never added (" + std::to_string(keyframes_.size()) + " stored)");
  }
  RevisitResult result;
  if (!query->features) return result;  // only possible for an old query
  const auto min_gap_ns = static_cast<std::int64_t>(std::llround(config_.min_time_gap_s * 1e9));
  struct Ranked {
    std::size_t index;
    float similarity;
  };
  std::vector<Ranked> ranked;
  const std::size_t gap = static_cast<std::size_t>(config_.min_keyframe_gap);
  for (std::size_t i = first_with_features_; i + gap <= query_index; ++i) {
    const Keyframe& k = keyframes_[i];
    if (query->stamp_ns - k.stamp_ns < min_gap_ns) break;  // stamps do not decrease
    ++result.eligible;
    const float similarity = globalSimilarity(query->global, k.global);
    if (similarity >= config_.min_similarity) ranked.push_back({i, similarity});
  }
  const std::size_t checks = std::min(ranked.size(), static_cast<std::size_t>(config_.max_checks));
  std::partial_sort(ranked.begin(), ranked.begin() + static_cast<std::ptrdiff_t>(checks),
                    ranked.end(), [](const Ranked& a, const Ranked& b) {
                      return a.similarity > b.similarity ||
                             (a.similarity == b.similarity && a.index < b.index);
                    });
  // The reference overlap (query with its predecessor), computed once a candidate needs it.
  std::optional<int> reference_inliers;
  const auto reference = [&]() {
    if (!reference_inliers) {
      reference_inliers = 0;
      if (query_index > 0 && keyframes_[query_index - 1].features) {
        reference_inliers =
            checkGeometry(*query->features, *keyframes_[query_index - 1].features, config_, camera_)
                .inliers;
      }
    }
    return *reference_inliers;
  };
  for (std::size_t r = 0; r < checks; ++r) {
    if (result.accepted.size() >= static_cast<std::size_t>(config_.max_candidates)) break;
    const Keyframe& k = keyframes_[ranked[r].index];
    RevisitCandidate candidate;
    candidate.keyframe_id = k.id;
    candidate.stamp_ns = k.stamp_ns;
    candidate.similarity = ranked[r].similarity;
    const auto start = Clock::now();
    candidate.check = checkGeometry(*query->features, *k.features, config_, camera_);
    candidate.check_time_s = secondsSince(start);
    if (candidate.check.accepted && config_.min_relative_inliers > 0.0) {
      candidate.reference_inliers = reference();
      candidate.check.accepted =
          candidate.check.inliers >= config_.min_relative_inliers * candidate.reference_inliers;
    }
    if (candidate.check.accepted) {
      result.accepted.push_back(candidate);
    } else {
      result.rejected.push_back(candidate);
    }
  }
  return result;
}

RevisitResult RevisitDetector::addAndDetect(std::int64_t keyframe_id, std::int64_t stamp_ns,
                                            const cv::Mat& rgb) {
  add(keyframe_id, stamp_ns, rgb);
  return detect(keyframe_id);
}

std::size_t RevisitDetector::memoryBytes() const {
  std::size_t bytes = 0;
  for (const Keyframe& k : keyframes_) {
    bytes += sizeof(Keyframe) + k.global.capacity() * sizeof(float);
    if (k.features) bytes += k.features->bytes();
  }
  return bytes;
}

}  // namespace carve::loop
