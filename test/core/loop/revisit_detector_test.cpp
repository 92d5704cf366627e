#include "carve_ros/core/loop/revisit_detector.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <map>

#include <opencv2/imgproc.hpp>

#include "carve_ros/core/common/error.h"
#include "carve_ros/core/dataset/dataset.h"
#include "test_support.h"

namespace carve::loop {
namespace {

constexpr std::int64_t kSecond = 1000000000;

cv::Mat texturedImage(int width, int height, std::uint64_t seed) {
  cv::RNG rng(seed);
  cv::Mat small(height / 12, width / 12, CV_8UC3);
  rng.fill(small, cv::RNG::UNIFORM, 0, 256);
  cv::Mat image;
  cv::resize(small, image, cv::Size(width, height), 0, 0, cv::INTER_NEAREST);
  for (int i = 0; i < 30; ++i) {
    cv::circle(image, cv::Point(rng.uniform(0, width), rng.uniform(0, height)), rng.uniform(3, 25),
               cv::Scalar(rng.uniform(0, 256), rng.uniform(0, 256), rng.uniform(0, 256)), 2);
  }
  return image;
}

cv::Mat shifted(const cv::Mat& image, double dx, double dy) {
  cv::Mat out;
  const cv::Mat shift = (cv::Mat_<double>(2, 3) << 1, 0, dx, 0, 1, dy);
  cv::warpAffine(image, out, shift, image.size(), cv::INTER_LINEAR, cv::BORDER_REFLECT);
  return out;
}

TEST(RevisitConfig, ValidateNamesTheBadFields) {
  EXPECT_EQ(RevisitConfig{}.validate(), "");
  RevisitConfig config;
  config.min_keyframe_gap = 0;
  config.ratio = 1.5;
  config.min_inliers = 3;
  config.descriptor.orb_features = 0;
  const std::string why = config.validate();
  for (const char* field : {"min_keyframe_gap", "ratio", "min_inliers", "orb_features"}) {
    EXPECT_NE(why.find(field), std::string::npos) << field << " in: " << why;
  }
  EXPECT_THROW(RevisitDetector{config}, Error);
  EXPECT_THROW(RevisitDetector(RevisitConfig{}, geometry::PinholeCamera{}), Error);
}

TEST(RevisitDetector, RejectsOutOfOrderKeyframesAndUnknownIds) {
  RevisitDetector detector(RevisitConfig{});
  const cv::Mat image = texturedImage(320, 240, 1);
  detector.add(5, 10 * kSecond, image);
  EXPECT_THROW(detector.add(5, 11 * kSecond, image), Error);  // id not increasing
  EXPECT_THROW(detector.add(6, 9 * kSecond, image), Error);   // stamp going back
  EXPECT_THROW(detector.detect(4), Error);
  EXPECT_THROW(detector.add(7, 12 * kSecond, cv::Mat()), Error);
  EXPECT_EQ(detector.size(), 1u);
}

// One place, then unrelated ones, then the first place again from nearly the same viewpoint.
TEST(RevisitDetector, FindsARevisitAndSkipsTheRecentPast) {
  RevisitConfig config;
  config.min_keyframe_gap = 5;
  config.min_time_gap_s = 5.0;
  const geometry::PinholeCamera camera{300.0, 300.0, 159.5, 119.5, 320, 240};
  RevisitDetector detector(config, camera);
  const cv::Mat place = texturedImage(320, 240, 7);
  // The same place right after: within both gaps, never a revisit.
  EXPECT_TRUE(detector.addAndDetect(0, 0, place).accepted.empty());
  EXPECT_TRUE(detector.addAndDetect(1, kSecond / 2, shifted(place, 2, 1)).accepted.empty());
  for (int i = 2; i < 12; ++i) {
    const auto r = detector.addAndDetect(i, i * kSecond, texturedImage(320, 240, 100 + i));
    EXPECT_TRUE(r.accepted.empty()) << "keyframe " << i;
  }
  const auto result = detector.addAndDetect(12, 12 * kSecond, shifted(place, 4, -3));
  ASSERT_FALSE(result.accepted.empty());
  EXPECT_LE(result.accepted.size(), static_cast<std::size_t>(config.max_candidates));
  const RevisitCandidate& best = result.accepted.front();
  EXPECT_TRUE(best.keyframe_id == 0 || best.keyframe_id == 1) << best.keyframe_id;
  EXPECT_GE(best.check.inliers, config.min_inliers);
  EXPECT_GE(best.check.inlier_ratio, config.min_inlier_ratio);
  EXPECT_LT(best.check.view_angle_deg, 5.0);
  EXPECT_GT(best.similarity, 0.8);
  // 13 stored; the time gap (stamps <= 7 s) leaves 0..7, within the keyframe gap (ids <= 7).
  EXPECT_EQ(result.eligible, 8);
  for (const auto& c : result.accepted) EXPECT_LE(c.keyframe_id, 1);
  EXPECT_GT(detector.memoryBytes(), 13u * 168u * sizeof(float));
}

TEST(RevisitDetector, BoundsTheKeypointSetsKept) {
  RevisitConfig config;
  config.min_keyframe_gap = 1;
  config.min_time_gap_s = 0.0;
  config.max_feature_sets = 3;
  RevisitDetector detector(config);
  const cv::Mat place = texturedImage(320, 240, 9);
  detector.add(0, 0, place);
  for (int i = 1; i < 6; ++i) detector.add(i, i * kSecond, texturedImage(320, 240, 200 + i));
  const std::size_t bytes = detector.memoryBytes();
  // Keyframe 0 lost its keypoints: the same image again finds nothing to verify against.
  const auto result = detector.addAndDetect(6, 6 * kSecond, place);
  EXPECT_TRUE(result.accepted.empty());
  EXPECT_EQ(result.eligible, 2);                      // keyframes 4 and 5 still hold keypoints
  EXPECT_LT(detector.memoryBytes(), bytes + 30000u);  // one set in, one set out
}

// --- Real data: every accepted candidate must be a true revisit -------------------------------

struct DetectorRun {
  int keyframes = 0;
  int accepted = 0;
  int accepted_true = 0;
  std::vector<std::pair<std::int64_t, std::int64_t>> pairs;  // (query, candidate) frame indices
};

// Feeds every `every`-th frame of `spec` to a detector (with the dataset's camera) and checks
// each accepted candidate against the ground truth: camera centres within 0.5 m and viewing
// directions within 30 degrees.
DetectorRun runDetector(const std::string& spec, int every, const RevisitConfig& config = {}) {
  const auto dataset = dataset::openDataset(spec);
  std::optional<RevisitDetector> detector;
  std::map<std::int64_t, Eigen::Isometry3d> poses;
  DetectorRun run;
  for (std::size_t i = 0; i < dataset->size(); i += static_cast<std::size_t>(every)) {
    const Frame frame = dataset->frame(i);
    if (!frame.ground_truth.T_W_C) throw Error(spec + ": frame without ground truth pose");
    if (!detector) {
      auto camera = frame.calibration ? frame.calibration : frame.ground_truth.camera;
      detector.emplace(config, camera);
    }
    const auto id = static_cast<std::int64_t>(i);
    poses[id] = *frame.ground_truth.T_W_C;
    const auto result = detector->addAndDetect(id, frame.stamp_ns, frame.rgb);
    ++run.keyframes;
    for (const auto& c : result.accepted) {
      const Eigen::Isometry3d& a = poses.at(id);
      const Eigen::Isometry3d& b = poses.at(c.keyframe_id);
      const double distance_m = (a.translation() - b.translation()).norm();
      const double angle_deg =
          std::acos(std::clamp(a.linear().col(2).dot(b.linear().col(2)), -1.0, 1.0)) * 180.0 / M_PI;
      const bool is_true = distance_m < 0.5 && angle_deg < 30.0;
      ++run.accepted;
      run.accepted_true += is_true ? 1 : 0;
      run.pairs.emplace_back(id, c.keyframe_id);
      std::printf(
          "  revisit %lld -> %lld: similarity %.2f, %d/%d inliers (ref %d), view %.1f "
          "deg; truth %.2f m %.1f deg%s\n",
          static_cast<long long>(id), static_cast<long long>(c.keyframe_id), c.similarity,
          c.check.inliers, c.check.matches, c.reference_inliers, c.check.view_angle_deg, distance_m,
          angle_deg, is_true ? "" : "  FALSE");
    }
  }
  return run;
}

TEST(RevisitDetectorData, RedkitchenLoopFindsTheReturnAndOnlyTrueRevisits) {
  CARVE_REQUIRE_SHARED(dir, "data/7scenes_redkitchen_loop");
  // A keyframe every 5 frames of the 500 (every 10th original frame, 1/3 s).
  const DetectorRun run = runDetector("7scenes:" + dir.string(), 5);
  EXPECT_EQ(run.keyframes, 100);
  EXPECT_EQ(run.accepted_true, run.accepted) << "a false revisit was accepted";
  // The return at the end of the walk: frames >= 460 of the 500 (original >= 920) see again
  // the places the first half saw.
  int at_the_end = 0;
  for (const auto& [query, candidate] : run.pairs) {
    if (query >= 460 && candidate < 250) ++at_the_end;
  }
  EXPECT_GE(at_the_end, 2);
}

TEST(RevisitDetectorData, RedkitchenWithoutRevisitAcceptsNone) {
  CARVE_REQUIRE_SHARED(dir, "data/7scenes_redkitchen");
  // Every 10th frame of the 300: the same keyframe spacing as the loop test's.
  const DetectorRun run = runDetector("7scenes:" + dir.string(), 10);
  EXPECT_EQ(run.keyframes, 30);
  EXPECT_EQ(run.accepted, 0);
}

// The built-in room on the orbit (9.4 m a lap at 1 m/s, 94 frames at 10 fps), a keyframe per
// frame (0.1 m apart).
TEST(RevisitDetectorData, SimOrbitBelowOneLapAcceptsNone) {
  const DetectorRun run =
      runDetector("sim:frames=90,width=320,height=240,fps=10,speed=1.0,path=orbit", 1);
  EXPECT_EQ(run.keyframes, 90);
  EXPECT_EQ(run.accepted, 0);
}

TEST(RevisitDetectorData, SimOrbitTwoLapsFindsTheSecondLapAndOnlyTrueRevisits) {
  const DetectorRun run =
      runDetector("sim:frames=200,width=320,height=240,fps=10,speed=1.0,path=orbit", 1);
  EXPECT_EQ(run.accepted_true, run.accepted) << "a false revisit was accepted";
  int second_lap = 0;
  for (const auto& [query, candidate] : run.pairs) {
    EXPECT_GE(query, 94) << "a revisit within the first lap";
    if (query >= 94) ++second_lap;
  }
  EXPECT_GE(second_lap, 5);
}

}  // namespace
}  // namespace carve::loop
