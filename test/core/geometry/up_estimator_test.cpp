#include "carve_ros/core/geometry/up_estimator.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <limits>
#include <map>
#include <optional>
#include <random>
#include <string>
#include <vector>

#include <gtest/gtest.h>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "carve_ros/core/common/error.h"
#include "carve_ros/core/geometry/gravity.h"
#include "carve_ros/core/geometry/rotation.h"
#include "carve_ros/core/geometry/surface_normals.h"
#include "test_support.h"

namespace carve::geometry {
namespace {

double angleDeg(const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
  return std::acos(std::clamp(a.normalized().dot(b.normalized()), -1.0, 1.0)) * 180.0 / M_PI;
}

Eigen::Matrix3d rotationDeg(const Eigen::Vector3d& axis, double deg) {
  return rotationFromAxisAngle(axis.normalized() * (deg * M_PI / 180.0));
}

// ---------------------------------------------------------------------------------------------
// A synthetic room in a gravity frame G (z up): axis-aligned rectangles, ray-cast per pixel.

struct Rect {
  int axis;                // the plane's normal axis
  double value;            // plane: p[axis] = value
  Eigen::Vector3d lo, hi;  // bounds on the other two axes
};

struct Scene {
  std::vector<Rect> rects;
  // A slanted rectangle (for the confidence test): n.p = c, inside |p - centre| <= radius.
  std::optional<Eigen::Vector3d> slant_n;
  double slant_c = 0.0;
  Eigen::Vector3d slant_centre = Eigen::Vector3d::Zero();
  double slant_radius = 0.0;
};

Rect horizontal(double z, double x0, double x1, double y0, double y1) {
  return Rect{2, z, Eigen::Vector3d(x0, y0, 0), Eigen::Vector3d(x1, y1, 0)};
}
Rect wallX(double x, double y0, double y1, double z0, double z1) {
  return Rect{0, x, Eigen::Vector3d(0, y0, z0), Eigen::Vector3d(0, y1, z1)};
}
Rect wallY(double y, double x0, double x1, double z0, double z1) {
  return Rect{1, y, Eigen::Vector3d(x0, 0, z0), Eigen::Vector3d(x1, 0, z1)};
}

// A 6 x 6 x 2.5 m room with a table (top at 0.75 m, sides) and a floor; ceiling optional.
Scene room(bool floor = true, bool table = true, bool ceiling = false) {
  Scene s;
  if (floor) s.rects.push_back(horizontal(0.0, -3, 3, -3, 3));
  if (ceiling) s.rects.push_back(horizontal(2.5, -3, 3, -3, 3));
  s.rects.push_back(wallX(-3, -3, 3, 0, 2.5));
  s.rects.push_back(wallX(3, -3, 3, 0, 2.5));
  s.rects.push_back(wallY(-3, -3, 3, 0, 2.5));
  s.rects.push_back(wallY(3, -3, 3, 0, 2.5));
  if (table) {
    s.rects.push_back(horizontal(0.75, -0.8, 0.8, -0.5, 0.5));
    s.rects.push_back(wallX(-0.8, -0.5, 0.5, 0, 0.75));
    s.rects.push_back(wallX(0.8, -0.5, 0.5, 0, 0.75));
    s.rects.push_back(wallY(-0.5, -0.8, 0.8, 0, 0.75));
    s.rects.push_back(wallY(0.5, -0.8, 0.8, 0, 0.75));
  }
  return s;
}

PinholeCamera networkCamera() { return PinholeCamera{470.0, 470.0, 259.0, 196.0, 518, 392}; }

// Depth (CV_32FC1 metres, NaN where nothing is hit) and, when `slant_confidence` >= 0, a
// confidence map of 1 with `slant_confidence` on the slanted rectangle.
cv::Mat render(const Scene& scene, const PinholeCamera& cam, const Eigen::Isometry3d& T_G_C,
               cv::Mat* confidence = nullptr, float slant_confidence = 1.0f) {
  cv::Mat depth(cam.height, cam.width, CV_32FC1, cv::Scalar(std::nanf("")));
  if (confidence) confidence->create(cam.height, cam.width, CV_32FC1);
  const Eigen::Vector3d o = T_G_C.translation();
  for (int v = 0; v < cam.height; ++v) {
    for (int u = 0; u < cam.width; ++u) {
      const Eigen::Vector3d ray = cam.ray(u, v);  // z = 1: the hit's t is its depth
      const Eigen::Vector3d d = T_G_C.linear() * ray;
      double best = std::numeric_limits<double>::infinity();
      bool slanted = false;
      for (const Rect& r : scene.rects) {
        if (std::abs(d[r.axis]) < 1e-12) continue;
        const double t = (r.value - o[r.axis]) / d[r.axis];
        if (!(t > 1e-6) || t >= best) continue;
        const Eigen::Vector3d p = o + t * d;
        const int a = (r.axis + 1) % 3, b = (r.axis + 2) % 3;
        if (p[a] < r.lo[a] || p[a] > r.hi[a] || p[b] < r.lo[b] || p[b] > r.hi[b]) continue;
        best = t;
      }
      if (scene.slant_n) {
        const double den = scene.slant_n->dot(d);
        if (std::abs(den) > 1e-12) {
          const double t = (scene.slant_c - scene.slant_n->dot(o)) / den;
          if (t > 1e-6 && t < best &&
              (o + t * d - scene.slant_centre).norm() <= scene.slant_radius) {
            best = t;
            slanted = true;
          }
        }
      }
      if (std::isfinite(best)) depth.at<float>(v, u) = static_cast<float>(best);
      if (confidence) confidence->at<float>(v, u) = slanted ? slant_confidence : 1.0f;
    }
  }
  return depth;
}

// An optical frame at `position` looking at `target` with `roll_deg` about the view axis.
Eigen::Isometry3d lookAt(const Eigen::Vector3d& position, const Eigen::Vector3d& target,
                         double roll_deg = 0.0) {
  const Eigen::Vector3d z = (target - position).normalized();
  const Eigen::Vector3d x = z.cross(Eigen::Vector3d::UnitZ()).normalized();  // right
  const Eigen::Vector3d y = z.cross(x);                                      // down
  Eigen::Matrix3d R;
  R << x, y, z;
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = R * rotationDeg(Eigen::Vector3d::UnitZ(), roll_deg);
  T.translation() = position;
  return T;
}

// Cameras on a circle around the table, looking at it from 1.5 m high, with a little roll.
std::vector<Eigen::Isometry3d> orbit(int count, double radius = 2.0) {
  std::vector<Eigen::Isometry3d> poses;
  for (int i = 0; i < count; ++i) {
    const double a = 2.0 * M_PI * i / count;
    poses.push_back(lookAt(Eigen::Vector3d(radius * std::cos(a), radius * std::sin(a), 1.5),
                           Eigen::Vector3d(0.3 * std::sin(3 * a), 0.2 * std::cos(2 * a), 0.6),
                           4.0 * std::sin(5.0 * a)));
  }
  return poses;
}

void addNoise(cv::Mat* depth, double relative, std::mt19937* rng) {
  std::normal_distribution<float> n(0.0f, static_cast<float>(relative));
  for (int v = 0; v < depth->rows; ++v) {
    for (int u = 0; u < depth->cols; ++u) {
      float& d = depth->at<float>(v, u);
      if (std::isfinite(d)) d *= std::max(0.05f, 1.0f + n(*rng));
    }
  }
}

// Feeds `poses` (in G) through R_W_G into an estimator.
void feed(UpEstimator* estimator, const Scene& scene, const std::vector<Eigen::Isometry3d>& poses,
          const Eigen::Matrix3d& R_W_G, double noise = 0.0, unsigned seed = 1) {
  std::mt19937 rng(seed);
  const PinholeCamera cam = networkCamera();
  Eigen::Isometry3d T_W_G = Eigen::Isometry3d::Identity();
  T_W_G.linear() = R_W_G;
  for (std::size_t i = 0; i < poses.size(); ++i) {
    cv::Mat depth = render(scene, cam, poses[i]);
    if (noise > 0.0) addNoise(&depth, noise, &rng);
    estimator->addKeyframe(static_cast<std::int64_t>(i), depth, cv::Mat(), cam, T_W_G * poses[i]);
  }
}

struct TiltCase {
  double tilt_deg;
  double noise;
};

class UpEstimatorTilt : public ::testing::TestWithParam<TiltCase> {};

TEST_P(UpEstimatorTilt, FindsTheFloorOfATiltedMapWithinOneDegree) {
  const TiltCase c = GetParam();
  const Eigen::Matrix3d R_W_G = rotationDeg(Eigen::Vector3d(1, 2, 0), c.tilt_deg);
  UpEstimator estimator;
  feed(&estimator, room(true, true, true), orbit(16), R_W_G, c.noise);
  const UpEstimate e = estimator.estimate();
  const Eigen::Vector3d true_up_W = R_W_G * Eigen::Vector3d::UnitZ();
  EXPECT_LT(angleDeg(e.up_W, true_up_W), 1.0) << "tilt " << c.tilt_deg << " noise " << c.noise;
  EXPECT_NEAR(e.angle_to_current_deg, c.tilt_deg, 1.0);
  EXPECT_EQ(e.keyframes, 16);
  EXPECT_EQ(e.supporting_keyframes, 16);  // every camera sees floor and table
  // Floor, table top and ceiling are a good part of what each camera sees.
  EXPECT_GT(e.support, 0.2 * 16);
  EXPECT_LT(e.support, 16.0 + 1e-6);
  EXPECT_GT(e.up_W.dot(Eigen::Vector3d::UnitZ()), 0.0);  // the current up's hemisphere
}

INSTANTIATE_TEST_SUITE_P(Tilts, UpEstimatorTilt,
                         ::testing::Values(TiltCase{0.0, 0.0}, TiltCase{8.0, 0.0},
                                           TiltCase{21.0, 0.0}, TiltCase{35.0, 0.0},
                                           TiltCase{21.0, 0.02}, TiltCase{35.0, 0.02}));

TEST(UpEstimator, WallsCannotWinEvenWhenTheyDominate) {
  // Cameras 1 m from the walls looking nearly level at them: mostly wall, a strip of floor.
  std::vector<Eigen::Isometry3d> poses;
  for (int i = 0; i < 12; ++i) {
    const double a = 2.0 * M_PI * i / 12;
    const Eigen::Vector3d p(1.8 * std::cos(a), 1.8 * std::sin(a), 1.4);
    poses.push_back(lookAt(p, p + Eigen::Vector3d(std::cos(a), std::sin(a), -0.35)));
  }
  const Eigen::Matrix3d R_W_G = rotationDeg(Eigen::Vector3d(0, 1, 0), 25.0);
  UpEstimator estimator;
  feed(&estimator, room(true, false), poses, R_W_G, 0.02);
  const UpEstimate e = estimator.estimate();
  EXPECT_LT(angleDeg(e.up_W, R_W_G * Eigen::Vector3d::UnitZ()), 1.0);
  EXPECT_LT(e.support, 0.5 * 12);  // the walls are the larger part, yet did not win

  // Walls only: nothing horizontal, so the estimate stays at the current up and nothing is
  // proposed, however tilted the map is.
  UpEstimator walls_only;
  feed(&walls_only, room(false, false), poses, R_W_G, 0.02);
  const UpEstimate w = walls_only.estimate();
  EXPECT_LT(w.support, 0.05 * 12);
  EXPECT_FALSE(walls_only.proposeRelevel().has_value());
}

TEST(UpEstimator, ASteeplyPitchedFirstWindowIsLevelledOntoTheFloorNotTheWallAhead) {
  // Cameras pitched 60 degrees down 1 m from a wall (the 7-Scenes cut at frame 100 looks so at
  // the counter): floor and table below, the wall's lower part in the top of the image. A map
  // levelled on the cameras' image-up is 60 degrees off; the wall ahead is 30 degrees from it.
  std::vector<Eigen::Isometry3d> poses;
  for (int i = 0; i < 12; ++i) {
    const Eigen::Vector3d p(-1.5 + 0.25 * i, 2.0, 1.5);
    const double yaw = 0.15 * std::sin(i);
    poses.push_back(lookAt(p, p + Eigen::Vector3d(std::sin(yaw), 0.5 * std::cos(yaw), -0.866)));
  }
  const Eigen::Vector3d image_up_G = -poses[0].linear().col(1);
  const Eigen::Matrix3d R_W_G =
      Eigen::Quaterniond::FromTwoVectors(image_up_G, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  const Eigen::Vector3d true_up_W = R_W_G * Eigen::Vector3d::UnitZ();
  ASSERT_NEAR(angleDeg(true_up_W, Eigen::Vector3d::UnitZ()), 60.0, 0.5);
  UpEstimator estimator;
  feed(&estimator, room(true, true), poses, R_W_G, 0.02);
  EXPECT_LT(angleDeg(estimator.estimate().up_W, true_up_W), 1.5);
  ASSERT_TRUE(estimator.proposeRelevel().has_value());

  // Without the upright-camera prior the cap must stay at 45 degrees: the floor is outside it
  // and the wall, sign ignored, is inside: the map would be levelled onto the wall.
  UpEstimatorConfig signless;
  signless.upright_cameras = false;
  signless.search_cap_deg = 45.0;
  UpEstimator old(signless);
  feed(&old, room(true, true), poses, R_W_G, 0.02);
  EXPECT_GT(angleDeg(old.estimate().up_W, true_up_W), 45.0);
}

TEST(UpEstimator, ConfidenceWeightsTheEvidence) {
  // A large ramp tilted 15 degrees beside the table: more area than the floor in view.
  Scene scene = room(true, true);
  scene.slant_n = rotationDeg(Eigen::Vector3d::UnitX(), 15.0) * Eigen::Vector3d::UnitZ();
  scene.slant_centre = Eigen::Vector3d(0, 0, 0.3);
  scene.slant_c = scene.slant_n->dot(scene.slant_centre);
  scene.slant_radius = 2.2;
  const PinholeCamera cam = networkCamera();
  auto run = [&](float ramp_confidence) {
    UpEstimator estimator;
    const auto poses = orbit(12, 2.6);
    for (std::size_t i = 0; i < poses.size(); ++i) {
      cv::Mat confidence;
      const cv::Mat depth = render(scene, cam, poses[i], &confidence, ramp_confidence);
      estimator.addKeyframe(static_cast<std::int64_t>(i), depth, confidence, cam, poses[i]);
    }
    return estimator.estimate().up_W;
  };
  // Trusted, the ramp wins; distrusted (below 0.1 x the median: masked), the floor does.
  EXPECT_LT(angleDeg(run(1.0f), *scene.slant_n), 1.0);
  EXPECT_LT(angleDeg(run(0.05f), Eigen::Vector3d::UnitZ()), 1.0);
  // Merely down-weighted (0.2 x), the floor and table still outweigh it.
  EXPECT_LT(angleDeg(run(0.2f), Eigen::Vector3d::UnitZ()), 1.0);
}

TEST(UpEstimator, DepthUnitsDoNotMatter) {
  const Eigen::Matrix3d R_W_G = rotationDeg(Eigen::Vector3d(1, 0, 0), 12.0);
  const auto poses = orbit(8);
  const Scene scene = room(true, true);
  const PinholeCamera cam = networkCamera();
  UpEstimator metres, millimetres;
  for (std::size_t i = 0; i < poses.size(); ++i) {
    Eigen::Isometry3d T_W_C = poses[i];
    T_W_C.linear() = R_W_G * T_W_C.linear();
    const cv::Mat depth = render(scene, cam, poses[i]);
    metres.addKeyframe(static_cast<std::int64_t>(i), depth, cv::Mat(), cam, T_W_C);
    // A window of another scale per keyframe (a network's normalised units).
    millimetres.addKeyframe(static_cast<std::int64_t>(i), depth * (1000.0 * (1 + i)), cv::Mat(),
                            cam, T_W_C);
  }
  const UpEstimate a = metres.estimate(), b = millimetres.estimate();
  EXPECT_LT(angleDeg(a.up_W, b.up_W), 0.05);
  EXPECT_NEAR(a.support, b.support, 1e-3 * a.support);
}

TEST(UpEstimator, ProposesARelevelOnlyPastTheThresholdAndWithSupport) {
  const Scene scene = room(true, true, true);
  const auto poses = orbit(12);
  for (const double tilt : {1.5, 2.5, 4.0, 10.0}) {
    const Eigen::Matrix3d R_W_G = rotationDeg(Eigen::Vector3d(2, -1, 0), tilt);
    UpEstimator estimator;
    feed(&estimator, scene, poses, R_W_G, 0.02);
    const auto proposal = estimator.proposeRelevel();
    ASSERT_EQ(proposal.has_value(), tilt > estimator.config().relevel_threshold_deg) << tilt;
    if (!proposal) continue;
    // It takes the estimated up onto z, minimally: its axis is horizontal and its angle is the
    // estimate's angle to z.
    const UpEstimate e = estimator.estimate();
    EXPECT_LT(angleDeg(*proposal * e.up_W, Eigen::Vector3d::UnitZ()), 1e-6);
    EXPECT_NEAR(rotationAngle(*proposal) * 180.0 / M_PI, e.angle_to_current_deg, 1e-6);
    EXPECT_NEAR(axisAngleFromRotation(*proposal).z(), 0.0, 1e-9);
    // And it levels the true floor to within a degree.
    EXPECT_LT(angleDeg(*proposal * R_W_G * Eigen::Vector3d::UnitZ(), Eigen::Vector3d::UnitZ()),
              1.0);
  }
  // Too few keyframes (min_keyframes 10), or too few seeing the floor: nothing proposed.
  const Eigen::Matrix3d R_W_G = rotationDeg(Eigen::Vector3d(1, 0, 0), 20.0);
  UpEstimator few;
  feed(&few, scene, std::vector<Eigen::Isometry3d>(poses.begin(), poses.begin() + 6), R_W_G);
  EXPECT_GT(few.estimate().angle_to_current_deg, 15.0);
  EXPECT_FALSE(few.proposeRelevel().has_value());
  UpEstimatorConfig strict;
  strict.min_supporting_keyframes = 13;
  UpEstimator unsupported(strict);
  feed(&unsupported, scene, poses, R_W_G);
  EXPECT_EQ(unsupported.estimate().supporting_keyframes, 12);
  EXPECT_FALSE(unsupported.proposeRelevel().has_value());
  strict.min_supporting_keyframes = 5;
  strict.min_support = 100.0;  // more keyframe-equivalents than 12 keyframes can give
  UpEstimator thin(strict);
  feed(&thin, scene, poses, R_W_G);
  EXPECT_FALSE(thin.proposeRelevel().has_value());
}

TEST(UpEstimator, CorrectionsReExpressTheEvidence) {
  const Scene scene = room(true, true);
  const auto poses = orbit(12);
  const Eigen::Matrix3d R_W_G = rotationDeg(Eigen::Vector3d(1, 1, 0), 18.0);
  UpEstimator estimator;
  feed(&estimator, scene, poses, R_W_G, 0.02);
  const auto proposal = estimator.proposeRelevel();
  ASSERT_TRUE(proposal.has_value());
  const UpEstimate before = estimator.estimate();
  estimator.applyCorrection(*proposal);
  const UpEstimate after = estimator.estimate();
  EXPECT_LT(after.angle_to_current_deg, 0.2);
  EXPECT_LT(angleDeg(after.up_W, *proposal * before.up_W), 0.2);
  EXPECT_NEAR(after.support, before.support, 0.02 * before.support);
  EXPECT_FALSE(estimator.proposeRelevel().has_value());  // once, not every keyframe

  // The same evidence fed in the corrected frame from the start gives the same estimate.
  UpEstimator fresh;
  feed(&fresh, scene, poses, *proposal * R_W_G, 0.02);
  EXPECT_LT(angleDeg(fresh.estimate().up_W, after.up_W), 0.2);

  // Per-keyframe pose updates by the same rotation agree with the global correction.
  UpEstimator moved;
  feed(&moved, scene, poses, R_W_G, 0.02);
  Eigen::Isometry3d T_Wp_W = Eigen::Isometry3d::Identity();
  T_Wp_W.linear() = *proposal;
  for (std::size_t i = 0; i < poses.size(); ++i) {
    Eigen::Isometry3d T_W_C = poses[i];
    T_W_C.linear() = R_W_G * T_W_C.linear();
    ASSERT_TRUE(moved.updatePose(static_cast<std::int64_t>(i), T_Wp_W * T_W_C));
  }
  EXPECT_LT(angleDeg(moved.estimate().up_W, after.up_W), 1e-6);
  EXPECT_FALSE(moved.updatePose(999, T_Wp_W));

  // A correction that is not a rotation is refused.
  EXPECT_THROW(estimator.applyCorrection(2.0 * Eigen::Matrix3d::Identity()), Error);
  EXPECT_THROW(estimator.applyCorrection(-Eigen::Matrix3d::Identity()), Error);
}

TEST(UpEstimator, LoopClosureLikePoseUpdatesMoveTheEstimate) {
  // Half the keyframes arrive tilted (a drifted segment), then a loop closure puts them back.
  const Scene scene = room(true, true);
  const auto poses = orbit(16);
  UpEstimator estimator;
  const PinholeCamera cam = networkCamera();
  const Eigen::Matrix3d drift = rotationDeg(Eigen::Vector3d(0, 1, 0), 12.0);
  for (std::size_t i = 0; i < poses.size(); ++i) {
    Eigen::Isometry3d T_W_C = poses[i];
    if (i >= 8) T_W_C.linear() = drift * T_W_C.linear();
    estimator.addKeyframe(static_cast<std::int64_t>(i), render(scene, cam, poses[i]), cv::Mat(),
                          cam, T_W_C);
  }
  // Two equal modes 12 degrees apart: the estimate is one of them, supported by half.
  const UpEstimate split = estimator.estimate();
  EXPECT_EQ(split.supporting_keyframes, 8);
  for (std::size_t i = 8; i < poses.size(); ++i) {
    ASSERT_TRUE(estimator.updatePose(static_cast<std::int64_t>(i), poses[i]));
  }
  const UpEstimate joined = estimator.estimate();
  EXPECT_LT(angleDeg(joined.up_W, Eigen::Vector3d::UnitZ()), 0.2);
  EXPECT_EQ(joined.supporting_keyframes, 16);
  EXPECT_GT(joined.support, 1.6 * split.support);
  // Removing and replacing keyframes.
  EXPECT_TRUE(estimator.removeKeyframe(3));
  EXPECT_FALSE(estimator.removeKeyframe(3));
  EXPECT_EQ(estimator.estimate().keyframes, 15);
  estimator.addKeyframe(5, render(scene, cam, poses[5]), cv::Mat(), cam, poses[5]);
  EXPECT_EQ(estimator.estimate().keyframes, 15);
  estimator.reset();
  EXPECT_EQ(estimator.estimate().keyframes, 0);
  EXPECT_EQ(estimator.estimate().support, 0.0);
  EXPECT_EQ(estimator.memoryBytes(), 0u);
}

TEST(UpEstimator, FoldingOldKeyframesBoundsMemoryAndKeepsTheEvidence) {
  const Scene scene = room(true, true, true);
  const auto poses = orbit(24);
  const Eigen::Matrix3d R_W_G = rotationDeg(Eigen::Vector3d(1, -1, 0), 15.0);
  UpEstimatorConfig bounded_config;
  bounded_config.max_keyframes = 6;
  UpEstimator bounded(bounded_config), unbounded;
  feed(&bounded, scene, poses, R_W_G, 0.02);
  feed(&unbounded, scene, poses, R_W_G, 0.02);
  EXPECT_EQ(bounded.liveKeyframes(), 6u);
  EXPECT_EQ(bounded.foldedKeyframes(), 18);
  const UpEstimate a = bounded.estimate(), b = unbounded.estimate();
  EXPECT_EQ(a.keyframes, 24);
  EXPECT_LT(angleDeg(a.up_W, b.up_W), 0.3);
  EXPECT_NEAR(a.support, b.support, 0.05 * b.support);
  EXPECT_EQ(a.supporting_keyframes, 6);  // live ones only
  // Per keyframe: at most max_bins_per_keyframe bins of 16 bytes plus bookkeeping.
  const std::size_t per_keyframe_bound = 16 * bounded_config.max_bins_per_keyframe + 256;
  EXPECT_LE(unbounded.memoryBytes(), 24 * per_keyframe_bound);
  EXPECT_LE(bounded.memoryBytes(), 6 * per_keyframe_bound + 6 * 32 * 32 * 16);
  // The folded part follows a correction: both level the same way.
  const auto p = bounded.proposeRelevel();
  ASSERT_TRUE(p.has_value());
  bounded.applyCorrection(*p);
  unbounded.applyCorrection(*p);
  EXPECT_LT(bounded.estimate().angle_to_current_deg, 0.3);
  EXPECT_LT(angleDeg(bounded.estimate().up_W, unbounded.estimate().up_W), 0.3);
  EXPECT_FALSE(bounded.updatePose(0, poses[0]));  // folded: no longer re-posable
}

TEST(UpEstimator, RejectsBadInputNamingIt) {
  UpEstimator estimator;
  const PinholeCamera cam = networkCamera();
  const cv::Mat depth(cam.height, cam.width, CV_32FC1, cv::Scalar(2.0f));
  const Eigen::Isometry3d I = Eigen::Isometry3d::Identity();
  auto message = [&](auto&& call) {
    try {
      call();
    } catch (const Error& e) {
      return std::string(e.what());
    }
    return std::string("no error");
  };
  EXPECT_NE(message([&] {
              estimator.addKeyframe(7, cv::Mat(cam.height, cam.width, CV_16UC1), cv::Mat(), cam, I);
            }).find("keyframe 7: depth"),
            std::string::npos);
  EXPECT_NE(message([&] {
              estimator.addKeyframe(8, depth, cv::Mat(10, 10, CV_32FC1), cam, I);
            }).find("keyframe 8: confidence"),
            std::string::npos);
  EXPECT_NE(message([&] {
              estimator.addKeyframe(9, depth, cv::Mat(), PinholeCamera{}, I);
            }).find("keyframe 9: camera"),
            std::string::npos);
  Eigen::Isometry3d sheared = I;
  sheared.linear()(0, 1) = 0.5;
  EXPECT_NE(message([&] {
              estimator.addKeyframe(10, depth, cv::Mat(), cam, sheared);
            }).find("keyframe 10: pose"),
            std::string::npos);
  EXPECT_EQ(estimator.estimate().keyframes, 0);
  // A flat wall in front of the camera is a valid keyframe.
  estimator.addKeyframe(11, depth, cv::Mat(), cam, I);
  EXPECT_EQ(estimator.estimate().keyframes, 1);

  UpEstimatorConfig c;
  EXPECT_EQ(c.validate(), "");
  c.current_up_W = Eigen::Vector3d::Zero();
  EXPECT_NE(c.validate().find("current_up_W"), std::string::npos);
  c = UpEstimatorConfig();
  c.search_cap_deg = 80.0;
  EXPECT_NE(c.validate().find("search_cap_deg"), std::string::npos);
  EXPECT_THROW(UpEstimator{c}, Error);
  c = UpEstimatorConfig();
  c.pixel_stride = 0;
  EXPECT_NE(c.validate().find("pixel_stride"), std::string::npos);
  c = UpEstimatorConfig();
  c.min_valid_fraction = 0.0;
  EXPECT_NE(c.validate().find("min_valid_fraction"), std::string::npos);
}

// ---------------------------------------------------------------------------------------------
// Real data: 7-Scenes redkitchen (ground-truth depth and poses; its world frame has no gravity).

struct SevenScenesFrame {
  cv::Mat depth_m;  // 518 x 392 (the network's crop of 640 x 480), NaN invalid
  Eigen::Isometry3d T_G_C = Eigen::Isometry3d::Identity();
};

PinholeCamera sevenScenesNetworkCamera() {
  return PinholeCamera{585.0, 585.0, 320.0, 240.0, 640, 480}.scaled(518.0 / 640.0, 392.0 / 480.0,
                                                                    518, 392);
}

std::vector<std::filesystem::path> framesOf(const std::filesystem::path& dir) {
  std::vector<std::filesystem::path> stems;
  for (const auto& entry : std::filesystem::directory_iterator(dir)) {
    const std::string name = entry.path().filename().string();
    const std::string suffix = ".depth.png";
    if (name.size() > suffix.size() &&
        name.compare(name.size() - suffix.size(), suffix.size(), suffix) == 0) {
      stems.push_back(dir / name.substr(0, name.size() - suffix.size()));
    }
  }
  std::sort(stems.begin(), stems.end());
  return stems;
}

// The 7-Scenes files read directly (the geometry tests do not link the dataset readers): uint16
// millimetres (0 and 65535 invalid) resized (nearest) to the network's 518 x 392, 4x4 pose.
Eigen::Isometry3d readPose(const std::filesystem::path& stem) {
  std::ifstream pose(stem.string() + ".pose.txt");
  Eigen::Matrix4d M;
  for (int i = 0; i < 16; ++i) pose >> M(i / 4, i % 4);
  if (!pose) throw Error("unreadable pose " + stem.string());
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = nearestRotation(M.topLeftCorner<3, 3>());
  T.translation() = M.topRightCorner<3, 1>();
  return T;
}

SevenScenesFrame readFrame(const std::filesystem::path& stem) {
  SevenScenesFrame f;
  const cv::Mat raw = cv::imread(stem.string() + ".depth.png", cv::IMREAD_UNCHANGED);
  if (raw.type() != CV_16UC1) throw Error("unreadable depth " + stem.string());
  cv::Mat metres(raw.size(), CV_32FC1);
  for (int v = 0; v < raw.rows; ++v) {
    for (int u = 0; u < raw.cols; ++u) {
      const std::uint16_t mm = raw.at<std::uint16_t>(v, u);
      metres.at<float>(v, u) = (mm == 0 || mm == 65535) ? std::nanf("") : mm * 0.001f;
    }
  }
  cv::resize(metres, f.depth_m, cv::Size(518, 392), 0, 0, cv::INTER_NEAREST);
  f.T_G_C = readPose(stem);
  return f;
}

// The true up of a sequence: the estimator over every frame's ground truth (no noise), searched
// around the cameras' own up, checked against refineUpWithNormals (independent code) on every
// 10th frame. Computed once per folder.
struct Truth {
  std::vector<std::filesystem::path> stems;
  std::vector<Eigen::Isometry3d> T_G_C;
  Eigen::Vector3d up_G = Eigen::Vector3d::UnitZ();
};

const Truth& truthOf(const std::filesystem::path& dir) {
  static std::map<std::string, Truth> cache;
  auto found = cache.find(dir.string());
  if (found != cache.end()) return found->second;
  Truth t;
  t.stems = framesOf(dir);
  for (const auto& stem : t.stems) t.T_G_C.push_back(readPose(stem));
  const PinholeCamera cam = sevenScenesNetworkCamera();
  UpEstimatorConfig config;
  config.current_up_W = estimateUpFromCameras(t.T_G_C);
  UpEstimator truth(config);
  std::vector<Eigen::Vector3d> normals;
  for (std::size_t i = 0; i < t.stems.size(); ++i) {
    const SevenScenesFrame f = readFrame(t.stems[i]);
    truth.addKeyframe(static_cast<std::int64_t>(i), f.depth_m, cv::Mat(), cam, f.T_G_C);
    if (i % 10 == 0) {
      const auto n = surfaceNormals(f.depth_m, cam, f.T_G_C, 8);
      normals.insert(normals.end(), n.begin(), n.end());
    }
  }
  const UpEstimate e = truth.estimate();
  t.up_G = e.up_W;
  const UpRefinement independent = refineUpWithNormals(config.current_up_W, normals);
  EXPECT_LT(angleDeg(independent.up, t.up_G), 2.0);
  EXPECT_GT(e.supporting_keyframes, static_cast<int>(t.stems.size() / 2));
  std::printf(
      "[ up ] %s: true up (%.4f %.4f %.4f): %.1f deg from the cameras' up, %.2f deg from "
      "refineUpWithNormals; support %.1f keyframe-equivalents, %d of %d frames supporting\n",
      dir.filename().c_str(), t.up_G.x(), t.up_G.y(), t.up_G.z(),
      angleDeg(t.up_G, config.current_up_W), angleDeg(independent.up, t.up_G), e.support,
      e.supporting_keyframes, e.keyframes);
  return cache.emplace(dir.string(), std::move(t)).first->second;
}

struct RealOptions {
  int keyframe_step = 2;  // every n-th frame of the folder is a keyframe
  std::size_t first = 0;  // first frame
  std::size_t count = std::numeric_limits<std::size_t>::max();  // keyframes at most
  double tilt_deg = 21.0;
  UpEstimatorConfig config;
  bool print = true;
};

struct RealRun {
  std::vector<double> error_deg;     // map up vs true up after each keyframe (and re-level)
  std::vector<double> estimate_deg;  // the estimate itself vs the true up
  std::vector<int> relevel_at;       // keyframes after which a re-level was applied
  double first_error_deg = 0.0;
  double add_ms = 0.0;      // mean addKeyframe time
  double propose_ms = 0.0;  // mean proposeRelevel (estimate) time
  double bytes_per_keyframe = 0.0;
};

// Every keyframe_step-th frame is fed with 2 % per-pixel depth noise (the ground-truth engine's
// depth=0.02), a scale per keyframe (a window's normalised units) and 0.5 degrees of rotation
// noise, in a map frame tilted tilt_deg off the true up (as a first-window anchor can be: on
// redkitchen 601-689 it was 21 degrees), re-levelled whenever proposed.
RealRun runOnSevenScenes(const std::filesystem::path& dir, const RealOptions& o) {
  const Truth& truth = truthOf(dir);
  const PinholeCamera cam = sevenScenesNetworkCamera();
  RealRun run;
  // Map frame W: levelled on the true up at the first camera, then tilted.
  const Eigen::Isometry3d T_L_G = gravityAlignedFrame(truth.T_G_C.at(o.first), truth.up_G);
  Eigen::Isometry3d T_W_G = Eigen::Isometry3d::Identity();
  T_W_G.linear() = rotationDeg(Eigen::Vector3d(1, 1, 0), o.tilt_deg) * T_L_G.linear();
  T_W_G.translation() = T_L_G.translation();
  Eigen::Matrix3d R_map_W = Eigen::Matrix3d::Identity();  // the re-levels applied so far
  const Eigen::Vector3d true_up_W = T_W_G.linear() * truth.up_G;
  run.first_error_deg = angleDeg(true_up_W, Eigen::Vector3d::UnitZ());

  std::mt19937 rng(7);
  std::normal_distribution<double> scale(0.0, 0.05), rot(0.0, 0.5 * M_PI / 180.0);
  UpEstimator estimator(o.config);
  double add_s = 0.0, propose_s = 0.0;
  int keyframe = 0;
  for (std::size_t i = o.first;
       i < truth.stems.size() && static_cast<std::size_t>(keyframe) < o.count;
       i += o.keyframe_step, ++keyframe) {
    SevenScenesFrame f = readFrame(truth.stems[i]);
    addNoise(&f.depth_m, 0.02, &rng);
    f.depth_m *= std::exp(scale(rng));
    Eigen::Isometry3d T_map_C = T_W_G * f.T_G_C;
    T_map_C.linear() = R_map_W * T_map_C.linear() *
                       rotationFromAxisAngle(Eigen::Vector3d(rot(rng), rot(rng), rot(rng)));
    const auto t0 = std::chrono::steady_clock::now();
    estimator.addKeyframe(keyframe, f.depth_m, cv::Mat(), cam, T_map_C);
    const auto t1 = std::chrono::steady_clock::now();
    const auto proposal = estimator.proposeRelevel();
    const auto t2 = std::chrono::steady_clock::now();
    add_s += std::chrono::duration<double>(t1 - t0).count();
    propose_s += std::chrono::duration<double>(t2 - t1).count();
    run.estimate_deg.push_back(angleDeg(estimator.estimate().up_W, R_map_W * true_up_W));
    if (proposal) {
      R_map_W = *proposal * R_map_W;
      estimator.applyCorrection(*proposal);
      run.relevel_at.push_back(keyframe);
    }
    run.error_deg.push_back(angleDeg(R_map_W * true_up_W, Eigen::Vector3d::UnitZ()));
  }
  run.add_ms = 1e3 * add_s / keyframe;
  run.propose_ms = 1e3 * propose_s / keyframe;
  run.bytes_per_keyframe = static_cast<double>(estimator.memoryBytes()) / keyframe;
  if (!o.print) return run;
  std::printf(
      "[ up ] %d keyframes (every %d-th frame from %zu), map tilted %.1f deg; re-levelled after",
      keyframe, o.keyframe_step, o.first, run.first_error_deg);
  for (int k : run.relevel_at) std::printf(" %d", k);
  std::printf("\n[ up ] keyframe: map error / estimate error (deg):");
  for (int k = 0; k < keyframe; ++k) {
    if (k < 12 || k % 25 == 0 || k == keyframe - 1) {
      std::printf(" %d: %.1f/%.1f", k, run.error_deg[k], run.estimate_deg[k]);
    }
  }
  std::printf(
      "\n[ up ] addKeyframe %.2f ms, proposeRelevel %.2f ms (518x392, stride %d), %.0f bytes per "
      "keyframe\n",
      run.add_ms, run.propose_ms, estimator.config().pixel_stride, run.bytes_per_keyframe);
  return run;
}

TEST(UpEstimatorRealData, LoopDataIsLevelledWithinFiveDegreesFromKeyframe100) {
  CARVE_REQUIRE_SHARED(dir, "data/7scenes_redkitchen_loop");
  const RealRun run = runOnSevenScenes(dir, RealOptions());
  ASSERT_EQ(run.error_deg.size(), 250u);
  EXPECT_NEAR(run.first_error_deg, 21.0, 1e-6);
  ASSERT_FALSE(run.relevel_at.empty());
  EXPECT_LE(run.relevel_at.size(), 3u);  // a re-level rebuilds the map: rarely
  for (std::size_t k = 100; k < run.error_deg.size(); ++k) {
    EXPECT_LT(run.error_deg[k], 5.0) << "keyframe " << k;
  }
}

TEST(UpEstimatorRealData, FirstThreeHundredFramesAreLevelledToo) {
  CARVE_REQUIRE_SHARED(dir, "data/7scenes_redkitchen");
  const RealRun run = runOnSevenScenes(dir, RealOptions());
  ASSERT_EQ(run.error_deg.size(), 150u);
  ASSERT_FALSE(run.relevel_at.empty());
  for (std::size_t k = 100; k < run.error_deg.size(); ++k) {
    EXPECT_LT(run.error_deg[k], 5.0) << "keyframe " << k;
  }
}

TEST(UpEstimatorRealData, ShortSegmentsFromAnywhereAreLevelled) {
  // The 45-frame bag cut from anywhere in the sequence (there: through the nodelet,
  // within 10 degrees): 45 consecutive frames of the loop data (3 s), each a keyframe.
  CARVE_REQUIRE_SHARED(dir, "data/7scenes_redkitchen_loop");
  for (const std::size_t first : {0u, 100u, 200u, 300u, 400u, 455u}) {
    RealOptions o;
    o.keyframe_step = 1;
    o.first = first;
    o.count = 45;
    o.print = false;
    const RealRun run = runOnSevenScenes(dir, o);
    ASSERT_EQ(run.error_deg.size(), 45u);
    EXPECT_EQ(run.relevel_at.size(), 1u) << "frames from " << first;
    EXPECT_LT(run.error_deg.back(), 5.0) << "frames from " << first;
    std::printf(
        "[ up ] 45 keyframes from frame %zu: re-levelled after keyframe %d, map up %.1f deg "
        "from the true up at the end (estimate %.1f)\n",
        first, run.relevel_at.empty() ? -1 : run.relevel_at.front(), run.error_deg.back(),
        run.estimate_deg.back());
  }
}

}  // namespace
}  // namespace carve::geometry
