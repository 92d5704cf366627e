#include "carve_ros/core/eval/trajectory_metrics.h"

#include <cmath>
#include <filesystem>
#include <fstream>

#include <gtest/gtest.h>

#include "carve_ros/core/common/error.h"
#include "carve_ros/core/eval/trajectory.h"

namespace carve::eval {
namespace {

StampedPose pose(double t, double x, double y, double z, double yaw_deg = 0.0) {
  StampedPose p;
  p.stamp_s = t;
  p.T_W_C.linear() =
      Eigen::AngleAxisd(yaw_deg * M_PI / 180.0, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  p.T_W_C.translation() = Eigen::Vector3d(x, y, z);
  return p;
}

std::filesystem::path tempFile(const std::string& name) {
  return std::filesystem::temp_directory_path() / ("carve_eval_" + name);
}

TEST(Associate, NearestWithinToleranceOneToOne) {
  const Trajectory a = {pose(1.000, 0, 0, 0), pose(1.100, 0, 0, 0), pose(1.200, 0, 0, 0)};
  const Trajectory b = {pose(1.005, 0, 0, 0), pose(1.130, 0, 0, 0), pose(1.190, 0, 0, 0),
                        pose(1.210, 0, 0, 0)};
  const auto pairs = associate(a, b, 0.02);
  // 1.000-1.005 (5 ms); 1.100 has nothing within 20 ms (1.130 is 30 ms away); 1.200 ties
  // 1.190/1.210 and takes the earlier.
  ASSERT_EQ(pairs.size(), 2u);
  EXPECT_EQ(pairs[0], std::make_pair(std::size_t{0}, std::size_t{0}));
  EXPECT_EQ(pairs[1], std::make_pair(std::size_t{2}, std::size_t{2}));

  // Two candidates for one pose: the closer one wins and the other stays unmatched.
  const Trajectory c = {pose(1.000, 0, 0, 0), pose(1.010, 0, 0, 0)};
  const Trajectory d = {pose(1.006, 0, 0, 0)};
  const auto greedy = associate(c, d, 0.02);
  ASSERT_EQ(greedy.size(), 1u);
  EXPECT_EQ(greedy[0].first, 1u);  // 4 ms beats 6 ms
  EXPECT_TRUE(associate(c, Trajectory{}, 0.02).empty());
}

TEST(TumTrajectory, RoundTripsAndSkipsComments) {
  const auto file = tempFile("roundtrip.tum");
  const Trajectory in = {pose(1305031102.175304, 1, 2, 3, 30), pose(1305031102.211214, -1, 0.5, 2)};
  writeTumTrajectory(file, in);
  const Trajectory out = readTumTrajectory(file);
  ASSERT_EQ(out.size(), 2u);
  EXPECT_NEAR(out[0].stamp_s, in[0].stamp_s, 1e-6);
  EXPECT_TRUE(out[0].T_W_C.isApprox(in[0].T_W_C, 1e-8));
  EXPECT_TRUE(out[1].T_W_C.isApprox(in[1].T_W_C, 1e-8));
  std::filesystem::remove(file);
}

TEST(TumTrajectory, MalformedLinesThrowNamingFileAndLine) {
  const auto file = tempFile("bad.tum");
  std::ofstream(file) << "# header\n1.0 0 0 0 0 0 0 1\n2.0 0 0 0 0 0 1\n";
  try {
    readTumTrajectory(file);
    FAIL() << "expected carve::Error";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("line 3"), std::string::npos) << e.what();
  }
  std::ofstream(file) << "1.0 0 0 zero 0 0 0 1\n";
  EXPECT_THROW(readTumTrajectory(file), Error);
  std::ofstream(file) << "1.0 0 0 0 0 0 0 0\n";  // zero quaternion
  EXPECT_THROW(readTumTrajectory(file), Error);
  EXPECT_THROW(readTumTrajectory(tempFile("missing.tum")), Error);
  std::filesystem::remove(file);
}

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
