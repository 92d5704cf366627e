#include "carve_ros/core/eval/trajectory_metrics.h"

#include <cmath>

#include <gtest/gtest.h>

#include "carve_ros/core/common/error.h"
#include "eval_fixtures.h"

namespace carve::eval {
namespace {

using test::pose;

TEST(Ate, NoAlignmentHandComputed) {
  // Errors along z: 0, 0, 0.3, 0.4 -> rmse sqrt((0.09 + 0.16) / 4) = 0.25, mean 0.175,
  // median (0 + 0.3) / 2 = 0.15, max 0.4.
  const Trajectory gt = {pose(0, 0, 0, 0), pose(1, 1, 0, 0), pose(2, 2, 0, 0), pose(3, 3, 0, 0)};
  const Trajectory est = {pose(0, 0, 0, 0), pose(1, 1, 0, 0), pose(2, 2, 0, 0.3),
                          pose(3, 3, 0, 0.4)};
  const auto r = computeAte(gt, est, TrajectoryAlignment::kNone);
  EXPECT_NEAR(r.rmse, 0.25, 1e-12);
  EXPECT_NEAR(r.mean, 0.175, 1e-12);
  EXPECT_NEAR(r.median, 0.15, 1e-12);
  EXPECT_NEAR(r.max, 0.4, 1e-12);
  EXPECT_EQ(r.pairs, 4u);
  EXPECT_DOUBLE_EQ(r.scale, 1.0);
}

TEST(Ate, RigidAndSimilarityAlignmentRemoveTheirTransforms) {
  const Trajectory gt = {pose(0, 0, 0, 0), pose(1, 1, 0, 0), pose(2, 1, 1, 0), pose(3, 0, 1, 1),
                         pose(4, 2, 2, 1)};
  const Eigen::Matrix3d R = Eigen::AngleAxisd(0.4, Eigen::Vector3d(1, 2, 3).normalized()).matrix();
  const Eigen::Vector3d t(0.5, -1.0, 2.0);
  Trajectory rigid, similar, offset;
  for (const auto& p : gt) {
    StampedPose q = p;
    q.T_W_C.translation() = R * p.T_W_C.translation() + t;
    rigid.push_back(q);
    q.T_W_C.translation() = 0.5 * (R * p.T_W_C.translation()) + t;
    similar.push_back(q);
    q.T_W_C.translation() = p.T_W_C.translation() + Eigen::Vector3d(0, 0.1, 0);
    offset.push_back(q);
  }
  EXPECT_LT(computeAte(gt, rigid, TrajectoryAlignment::kSe3).rmse, 1e-9);
  EXPECT_GT(computeAte(gt, similar, TrajectoryAlignment::kSe3).rmse, 0.1);
  const auto sim = computeAte(gt, similar, TrajectoryAlignment::kSim3);
  EXPECT_LT(sim.rmse, 1e-9);
  EXPECT_NEAR(sim.scale, 2.0, 1e-9);  // est is half size: scale gt/est = 2
  // A constant 10 cm offset: 0.1 everywhere without alignment, 0 with it.
  const auto none = computeAte(gt, offset, TrajectoryAlignment::kNone);
  EXPECT_NEAR(none.rmse, 0.1, 1e-12);
  EXPECT_NEAR(none.max, 0.1, 1e-12);
  EXPECT_LT(computeAte(gt, offset, TrajectoryAlignment::kSe3).rmse, 1e-9);
}

TEST(Ate, TooFewAssociationsOrDegenerateThrow) {
  const Trajectory gt = {pose(0, 0, 0, 0), pose(1, 1, 0, 0), pose(2, 2, 1, 0)};
  const Trajectory late = {pose(10, 0, 0, 0), pose(11, 1, 0, 0), pose(12, 2, 1, 0)};
  EXPECT_THROW(computeAte(gt, late), Error);
  const Trajectory line = {pose(0, 0, 0, 0), pose(1, 1, 0, 0), pose(2, 2, 0, 0)};
  EXPECT_THROW(computeAte(line, line, TrajectoryAlignment::kSim3), Error);  // collinear
  EXPECT_NO_THROW(computeAte(line, line, TrajectoryAlignment::kNone));
  EXPECT_THROW(parseTrajectoryAlignment("sim"), Error);
}

TEST(Rpe, TranslationHandComputed) {
  // Relative motions 1 m then 1 m (gt) vs 1 m then 1.5 m (est): errors 0 and 0.5 ->
  // trans_rmse sqrt(0.25 / 2) = 0.353553.
  const Trajectory gt = {pose(0, 0, 0, 0), pose(1, 1, 0, 0), pose(2, 2, 0, 0)};
  const Trajectory est = {pose(0, 0, 0, 0), pose(1, 1, 0, 0), pose(2, 2.5, 0, 0)};
  const auto r = computeRpe(gt, est, 1, TrajectoryAlignment::kNone);
  EXPECT_NEAR(r.trans_rmse, std::sqrt(0.125), 1e-12);
  EXPECT_NEAR(r.rot_rmse_deg, 0.0, 1e-9);
  EXPECT_EQ(r.pairs, 2u);
  // delta 2: one pair, error 0.5.
  const auto r2 = computeRpe(gt, est, 2, TrajectoryAlignment::kNone);
  EXPECT_EQ(r2.pairs, 1u);
  EXPECT_NEAR(r2.trans_rmse, 0.5, 1e-12);
  EXPECT_THROW(computeRpe(gt, est, 3, TrajectoryAlignment::kNone), Error);
  EXPECT_THROW(computeRpe(gt, est, 0, TrajectoryAlignment::kNone), Error);
}

TEST(Rpe, RotationAndScale) {
  // A static gt and an estimate that turns 2 degrees per frame about z: every relative error
  // is a 2-degree rotation.
  Trajectory gt, est;
  for (int i = 0; i < 5; ++i) {
    gt.push_back(pose(i, 0, 0, 0));
    est.push_back(pose(i, 0, 0, 0, 2.0 * i));
  }
  const auto r = computeRpe(gt, est, 1, TrajectoryAlignment::kNone);
  EXPECT_NEAR(r.rot_rmse_deg, 2.0, 1e-9);
  EXPECT_NEAR(r.trans_rmse, 0.0, 1e-12);
  EXPECT_EQ(r.pairs, 4u);
  // An estimate at 1.1x scale: 0.1 m per metre without alignment, 0 with Sim(3).
  Trajectory g2, e2;
  for (int i = 0; i < 5; ++i) {
    g2.push_back(pose(i, i, 0.2 * i * i, 0));
    e2.push_back(pose(i, 1.1 * i, 1.1 * 0.2 * i * i, 0));
  }
  EXPECT_LT(computeRpe(g2, e2, 1, TrajectoryAlignment::kSim3).trans_rmse, 1e-9);
  EXPECT_GT(computeRpe(g2, e2, 1, TrajectoryAlignment::kNone).trans_rmse, 0.1);
  // Rigid alignment does not change RPE.
  EXPECT_NEAR(computeRpe(g2, e2, 1, TrajectoryAlignment::kSe3).trans_rmse,
              computeRpe(g2, e2, 1, TrajectoryAlignment::kNone).trans_rmse, 1e-12);
}

}  // namespace
}  // namespace carve::eval
