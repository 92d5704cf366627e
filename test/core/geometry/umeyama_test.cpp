#include "carve_ros/core/geometry/umeyama.h"

#include <random>
#include <tuple>

#include <gtest/gtest.h>

#include "carve_ros/core/common/error.h"

#include "carve_ros/core/geometry/robust_sim3.h"
#include "test_helpers.h"

namespace carve::geometry {
namespace {

using testing::applyAll;
using testing::randomCloud;
using testing::randomSim3;

// (points, noise sigma as a fraction of the cloud extent)
class UmeyamaSweep : public ::testing::TestWithParam<std::tuple<int, double>> {};

TEST_P(UmeyamaSweep, RecoversKnownSim3) {
  const auto [n, noise] = GetParam();
  std::mt19937 rng(42 + n);
  std::normal_distribution<double> gauss(0.0, 1.0);
  for (int trial = 0; trial < 5; ++trial) {
    const Sim3 truth = randomSim3(rng);
    const Eigen::Matrix3Xd src = randomCloud(rng, n, 2.0);
    Eigen::Matrix3Xd dst = applyAll(truth, src);
    for (int i = 0; i < n; ++i) {
      dst.col(i) += truth.scale * noise * 2.0 * Eigen::Vector3d(gauss(rng), gauss(rng), gauss(rng));
    }
    const auto est = umeyama(src, dst);
    ASSERT_TRUE(est.has_value());
    // Tolerance follows the estimator's standard error ~ noise / sqrt(n).
    const double tol = noise == 0.0 ? 1e-9 : 8.0 * noise / std::sqrt(static_cast<double>(n));
    EXPECT_NEAR(std::log(est->scale / truth.scale), 0.0, tol + 1e-12);
    EXPECT_LT(rotationDistance(est->R, truth.R), tol + 1e-9);
    EXPECT_LT((est->t - truth.t).norm() / truth.scale, 4.0 * tol + 1e-9);
  }
}

INSTANTIATE_TEST_SUITE_P(SizesAndNoise, UmeyamaSweep,
                         ::testing::Combine(::testing::Values(3, 10, 100, 5000),
                                            ::testing::Values(0.0, 0.001, 0.01)),
                         [](const auto& info) {
                           return "n" + std::to_string(std::get<0>(info.param)) + "_noise" +
                                  std::to_string(static_cast<int>(std::get<1>(info.param) * 1e4));
                         });

TEST(Umeyama, Se3AndFixedScaleModes) {
  std::mt19937 rng(7);
  Sim3 truth = randomSim3(rng);
  const Eigen::Matrix3Xd src = randomCloud(rng, 50);
  const Eigen::Matrix3Xd dst = applyAll(truth, src);
  const auto fixed =
      umeyama(src, dst, Eigen::VectorXd::Ones(50), UmeyamaMode::kFixedScale, truth.scale);
  ASSERT_TRUE(fixed);
  EXPECT_DOUBLE_EQ(fixed->scale, truth.scale);
  EXPECT_LT((fixed->t - truth.t).norm(), 1e-9);
  truth.scale = 1.0;
  const auto rigid = umeyama(src, applyAll(truth, src), UmeyamaMode::kSe3);
  ASSERT_TRUE(rigid);
  EXPECT_DOUBLE_EQ(rigid->scale, 1.0);
  EXPECT_LT(rotationDistance(rigid->R, truth.R), 1e-9);
}

TEST(Umeyama, WeightsSelectTheSubset) {
  std::mt19937 rng(8);
  const Sim3 truth = randomSim3(rng);
  const Eigen::Matrix3Xd src = randomCloud(rng, 40);
  Eigen::Matrix3Xd dst = applyAll(truth, src);
  Eigen::VectorXd w = Eigen::VectorXd::Ones(40);
  for (int i = 0; i < 10; ++i) {
    dst.col(i) += Eigen::Vector3d(100, -50, 20);
    w[i] = 0.0;
  }
  const auto est = umeyama(src, dst, w);
  ASSERT_TRUE(est);
  EXPECT_NEAR(est->scale, truth.scale, 1e-9);
}

TEST(Umeyama, DegenerateInputsGiveNullopt) {
  Eigen::Matrix3Xd two(3, 2);
  two << 0, 1, 0, 0, 0, 0;
  EXPECT_FALSE(umeyama(two, two).has_value());
  Eigen::Matrix3Xd line(3, 5);
  for (int i = 0; i < 5; ++i) line.col(i) = Eigen::Vector3d(i, 2.0 * i, -i);
  EXPECT_FALSE(umeyama(line, line).has_value());
}

// The one-pass sums about reference points give the two-pass closed form: with references far
// from the data too, and with the same degenerate cases.
TEST(Umeyama, FromSumsMatchesTheClosedForm) {
  std::mt19937 rng(21);
  std::uniform_real_distribution<double> uni(0.1, 2.0);
  const Sim3 truth = randomSim3(rng);
  const int n = 500;
  const Eigen::Matrix3Xd src = randomCloud(rng, n, 2.0);
  Eigen::Matrix3Xd dst = applyAll(truth, src);
  Eigen::VectorXd w(n);
  std::normal_distribution<double> gauss(0.0, 0.01);
  for (int i = 0; i < n; ++i) {
    dst.col(i) += Eigen::Vector3d(gauss(rng), gauss(rng), gauss(rng));
    w[i] = i % 7 == 0 ? 0.0 : uni(rng);
  }
  for (const UmeyamaMode mode : {UmeyamaMode::kSim3, UmeyamaMode::kSe3, UmeyamaMode::kFixedScale}) {
    const auto expected = umeyama(src, dst, w, mode, 0.7);
    ASSERT_TRUE(expected);
    for (const double offset : {0.0, 10.0}) {
      const Eigen::Vector3d c_src = src.rowwise().mean() + Eigen::Vector3d::Constant(offset);
      const Eigen::Vector3d c_dst = dst.rowwise().mean() - Eigen::Vector3d::Constant(offset);
      UmeyamaSums sums;
      for (int i = 0; i < n; ++i) {
        if (w[i] > 0.0) sums.add(w[i], src.col(i) - c_src, dst.col(i) - c_dst);
      }
      const auto got = umeyamaFromSums(sums, c_src, c_dst, mode, 0.7);
      ASSERT_TRUE(got);
      EXPECT_NEAR(got->scale, expected->scale, 1e-9 * expected->scale);
      EXPECT_LT((got->R - expected->R).norm(), 1e-9);
      EXPECT_LT((got->t - expected->t).norm(), 1e-8 * (1.0 + expected->t.norm()));
    }
  }
  UmeyamaSums two;
  two.add(1.0, Eigen::Vector3d(0, 0, 0), Eigen::Vector3d(0, 0, 0));
  two.add(1.0, Eigen::Vector3d(1, 0, 0), Eigen::Vector3d(1, 0, 0));
  EXPECT_FALSE(umeyamaFromSums(two, Eigen::Vector3d::Zero(), Eigen::Vector3d::Zero()));
  UmeyamaSums line;
  for (int i = 0; i < 5; ++i) {
    line.add(1.0, Eigen::Vector3d(i, 2.0 * i, -i), Eigen::Vector3d(i, 2.0 * i, -i));
  }
  EXPECT_FALSE(umeyamaFromSums(line, Eigen::Vector3d::Zero(), Eigen::Vector3d::Zero()));
}

// One workspace through fits of different sizes gives what the plain overload gives, bit for
// bit, and leaves the residuals and weights of the last fit in it.
TEST(RobustUmeyama, ReusedWorkspaceGivesThePlainResult) {
  std::mt19937 rng(17);
  std::uniform_real_distribution<double> uni(-10.0, 10.0);
  RobustSim3Workspace ws;
  for (const int n : {3000, 500, 4000}) {
    const Sim3 truth = randomSim3(rng);
    const Eigen::Matrix3Xd src = randomCloud(rng, n, 2.0);
    Eigen::Matrix3Xd dst = applyAll(truth, src);
    for (int i = 0; i < n; i += 4) dst.col(i) = Eigen::Vector3d(uni(rng), uni(rng), uni(rng));
    const Eigen::VectorXd prior = Eigen::VectorXd::Ones(n);
    RobustSim3Config config;
    const auto start = umeyama(src, dst, prior);
    ASSERT_TRUE(start);
    const auto plain = robustUmeyama(src, dst, prior, *start, config);
    const auto reused = robustUmeyama(src, dst, prior, *start, config, &ws);
    ASSERT_TRUE(plain.ok);
    EXPECT_EQ(reused.ok, plain.ok);
    EXPECT_EQ(reused.iterations, plain.iterations);
    EXPECT_EQ(reused.transform.scale, plain.transform.scale);
    EXPECT_EQ(reused.transform.R, plain.transform.R);
    EXPECT_EQ(reused.transform.t, plain.transform.t);
    EXPECT_EQ(reused.inliers, plain.inliers);
    EXPECT_EQ(reused.sigma, plain.sigma);
    ASSERT_EQ(ws.residuals.size(), static_cast<std::size_t>(n));
    ASSERT_EQ(ws.weights.size(), static_cast<std::size_t>(n));
    EXPECT_EQ(Eigen::Map<const Eigen::VectorXd>(ws.residuals.data(), n), plain.residuals);
    EXPECT_EQ(Eigen::Map<const Eigen::VectorXd>(ws.weights.data(), n), plain.weights);
    EXPECT_NEAR(std::log(plain.transform.scale / truth.scale), 0.0, 1e-6);
    EXPECT_EQ(reused.residuals.size(), 0);
  }
}

// truth(src) with 1 % noise, and every 10 points 3 gross outliers anywhere in a 20 m box.
Eigen::Matrix3Xd withGrossOutliers(std::mt19937& rng, const Sim3& truth,
                                   const Eigen::Matrix3Xd& src) {
  std::normal_distribution<double> gauss(0.0, 1.0);
  std::uniform_real_distribution<double> uni(-10.0, 10.0);
  Eigen::Matrix3Xd dst = applyAll(truth, src);
  for (int i = 0; i < dst.cols(); ++i) {
    if (i % 10 < 3) {
      dst.col(i) = truth.apply(Eigen::Vector3d(uni(rng), uni(rng), uni(rng)));
    } else {
      dst.col(i) += truth.scale * 0.01 * Eigen::Vector3d(gauss(rng), gauss(rng), gauss(rng));
    }
  }
  return dst;
}

// 30% gross outliers whose prior weight (confidence) looks as good as the inliers'.
class RobustOutliers : public ::testing::TestWithParam<RobustLoss> {};

TEST_P(RobustOutliers, SurvivesThirtyPercentGrossOutliers) {
  std::mt19937 rng(11);
  for (int trial = 0; trial < 5; ++trial) {
    const Sim3 truth = randomSim3(rng);
    const int n = 2000;
    const Eigen::Matrix3Xd src = randomCloud(rng, n, 2.0);
    const Eigen::Matrix3Xd dst = withGrossOutliers(rng, truth, src);
    RobustSim3Config config;
    config.loss = GetParam();
    config.max_iterations = 30;
    const auto result = robustUmeyama(src, dst, Eigen::VectorXd::Ones(n), config);
    ASSERT_TRUE(result.ok);
    EXPECT_NEAR(std::log(result.transform.scale / truth.scale), 0.0, 5e-3);
    EXPECT_LT(rotationDistance(result.transform.R, truth.R), 5e-3);
    EXPECT_LT((result.transform.t - truth.t).norm() / truth.scale, 2e-2);
    EXPECT_GT(result.inliers, static_cast<int>(0.65 * n));
    EXPECT_LT(result.inliers, static_cast<int>(0.75 * n));
    // The plain closed form is pulled far off by the same outliers.
    const auto plain = umeyama(src, dst);
    ASSERT_TRUE(plain);
    EXPECT_GT(std::abs(std::log(plain->scale / truth.scale)), 0.05);
  }
}

// Iterations on a subsample, the last ones on all: as accurate as every iteration on all.
TEST(RobustUmeyama, SubsampledIterationsMatchTheFullFit) {
  std::mt19937 rng(23);
  for (int trial = 0; trial < 3; ++trial) {
    const Sim3 truth = randomSim3(rng);
    const int n = 50000;
    const Eigen::Matrix3Xd src = randomCloud(rng, n, 2.0);
    const Eigen::Matrix3Xd dst = withGrossOutliers(rng, truth, src);
    const Eigen::VectorXd prior = Eigen::VectorXd::Ones(n);
    for (const UmeyamaMode mode : {UmeyamaMode::kSim3, UmeyamaMode::kFixedScale}) {
      RobustSim3Config config;
      config.mode = mode;
      const Sim3 start = mode == UmeyamaMode::kSim3 ? *umeyama(src, dst, prior) : [&] {
        Sim3 s = *umeyama(src, dst, prior);
        s.scale = truth.scale * 1.01;
        return s;
      }();
      const auto full = robustUmeyama(src, dst, prior, start, config);
      config.iteration_sample = 10000;
      const auto sampled = robustUmeyama(src, dst, prior, start, config);
      ASSERT_TRUE(full.ok);
      ASSERT_TRUE(sampled.ok);
      // The subsample's (until converged), then those on all.
      EXPECT_LE(sampled.iterations, config.max_iterations + config.full_iterations);
      EXPECT_NEAR(std::log(sampled.transform.scale / full.transform.scale), 0.0, 1e-4);
      EXPECT_LT(rotationDistance(sampled.transform.R, full.transform.R), 1e-4);
      EXPECT_LT((sampled.transform.t - full.transform.t).norm() / truth.scale, 1e-3);
      EXPECT_LT(rotationDistance(sampled.transform.R, truth.R), 5e-3);
      EXPECT_NEAR(sampled.inliers, full.inliers, 0.002 * n);
      EXPECT_NEAR(sampled.sigma, full.sigma, 0.01 * full.sigma);
    }
  }
  RobustSim3Config bad;
  bad.iteration_sample = -1;
  EXPECT_FALSE(bad.validate().empty());
  bad.iteration_sample = 0;
  bad.full_iterations = 0;
  EXPECT_FALSE(bad.validate().empty());
}

INSTANTIATE_TEST_SUITE_P(Redescending, RobustOutliers,
                         ::testing::Values(RobustLoss::kGemanMcClure, RobustLoss::kCauchy,
                                           RobustLoss::kTukey),
                         [](const auto& info) { return robustLossName(info.param); });

TEST(RobustLoss, WeightsAndNames) {
  EXPECT_DOUBLE_EQ(robustWeight(RobustLoss::kHuber, 0.5, 1.0), 1.0);
  EXPECT_DOUBLE_EQ(robustWeight(RobustLoss::kHuber, 4.0, 1.0), 0.25);
  EXPECT_DOUBLE_EQ(robustWeight(RobustLoss::kGemanMcClure, 1.0, 1.0), 0.25);
  EXPECT_DOUBLE_EQ(robustWeight(RobustLoss::kCauchy, 1.0, 1.0), 0.5);
  EXPECT_DOUBLE_EQ(robustWeight(RobustLoss::kTukey, 2.0, 1.0), 0.0);
  EXPECT_EQ(robustLossFromName("geman_mcclure"), RobustLoss::kGemanMcClure);
  EXPECT_THROW(robustLossFromName("bogus"), Error);
}

}  // namespace
}  // namespace carve::geometry
