#include "carve_ros/core/loop/pose_graph.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <random>
#include <string>
#include <vector>

#include "carve_ros/core/common/error.h"
#include "carve_ros/core/geometry/rotation.h"

namespace carve::loop {
namespace {

using geometry::RobustLoss;
using geometry::Sim3;

constexpr double kPi = 3.14159265358979323846;

Sim3 makeSim3(const Eigen::Vector3d& axis_angle, const Eigen::Vector3d& t, double scale) {
  Sim3 S;
  S.R = geometry::rotationFromAxisAngle(axis_angle);
  S.t = t;
  S.scale = scale;
  return S;
}

// Windows around a circle of radius 5 m; each window's frame has its own scale (as a network's
// windows do). Odometry is the true relative Sim(3) with a systematic drift (rotation about a
// tilted axis, growing scale) plus noise: chained, it ends far from the start.
struct LoopScene {
  std::vector<Sim3> truth;     // S_W_i
  std::vector<Sim3> odometry;  // measured S_i_i+1
  std::vector<Sim3> chained;   // S_W_i from chaining the odometry from the true S_W_0

  // n windows, per_lap of them per turn (0: one turn); later turns run 0.1 m higher.
  explicit LoopScene(int n, int per_lap = 0, double drift_rot_deg = 0.4,
                     double drift_log_scale = 0.005, unsigned seed = 7) {
    if (per_lap <= 0) per_lap = n;
    std::mt19937 rng(seed);
    std::normal_distribution<double> noise(0.0, 1.0);
    for (int i = 0; i < n; ++i) {
      const double a = 2.0 * kPi * i / per_lap;
      const double z = 0.3 * std::sin(2 * a) + 0.1 * (i / per_lap);
      truth.push_back(makeSim3(Eigen::Vector3d(0.1 * std::sin(3 * a), 0.05, a + kPi / 2),
                               Eigen::Vector3d(5 * std::cos(a), 5 * std::sin(a), z),
                               std::exp(0.2 * std::sin(3 * a))));
    }
    const Eigen::Vector3d axis = Eigen::Vector3d(0.3, 0.2, 1.0).normalized();
    chained.push_back(truth[0]);
    for (int i = 0; i + 1 < n; ++i) {
      const Sim3 rel = truth[i].inverse() * truth[i + 1];
      const Eigen::Vector3d rot_noise(noise(rng), noise(rng), noise(rng));
      const Eigen::Vector3d t_noise(noise(rng), noise(rng), noise(rng));
      const Sim3 drift = makeSim3(axis * drift_rot_deg * kPi / 180 + rot_noise * 0.001,
                                  t_noise * 0.005, std::exp(drift_log_scale + 0.001 * noise(rng)));
      odometry.push_back(rel * drift);
      chained.push_back(chained.back() * odometry.back());
    }
  }
  Sim3 trueRelative(int i, int j) const { return truth[i].inverse() * truth[j]; }
};

PoseGraph chainGraph(const LoopScene& scene, const PoseGraphConfig& config = {}) {
  PoseGraph graph(config);
  for (std::size_t i = 0; i < scene.chained.size(); ++i) {
    graph.addNode(static_cast<NodeId>(i), scene.chained[i]);
  }
  for (std::size_t i = 0; i < scene.odometry.size(); ++i) {
    graph.addOdometryEdge(static_cast<NodeId>(i), static_cast<NodeId>(i + 1), scene.odometry[i]);
  }
  return graph;
}

double positionError(const Sim3& a, const Sim3& b) { return (a.t - b.t).norm(); }

double ate(const PoseGraph& graph, const LoopScene& scene) {
  double sum = 0.0;
  for (std::size_t i = 0; i < scene.truth.size(); ++i) {
    const double e = positionError(graph.pose(static_cast<NodeId>(i)), scene.truth[i]);
    sum += e * e;
  }
  return std::sqrt(sum / scene.truth.size());
}

double ate(const std::vector<Sim3>& poses, const LoopScene& scene) {
  double sum = 0.0;
  for (std::size_t i = 0; i < scene.truth.size(); ++i) {
    const double e = positionError(poses[i], scene.truth[i]);
    sum += e * e;
  }
  return std::sqrt(sum / scene.truth.size());
}

void expectSim3Near(const Sim3& a, const Sim3& b, double tol) {
  EXPECT_NEAR(a.scale, b.scale, tol);
  EXPECT_LT((a.R - b.R).norm(), tol);
  EXPECT_LT((a.t - b.t).norm(), tol);
}

TEST(PoseGraph, RelativeErrorMatchesTheSolverResidual) {
  // The auto-diffed functor and plain Sim3 arithmetic agree on the error of a random edge.
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  for (int trial = 0; trial < 20; ++trial) {
    const auto random = [&] {
      return makeSim3(Eigen::Vector3d(u(rng), u(rng), u(rng)),
                      3 * Eigen::Vector3d(u(rng), u(rng), u(rng)), std::exp(u(rng)));
    };
    const Sim3 S_W_i = random(), S_W_j = random(), S_i_j = random();
    PoseGraph graph;
    graph.addNode(1, S_W_i);
    graph.addNode(2, S_W_j);
    const EdgeId e = graph.addLoopEdge(1, 2, S_i_j);
    const Eigen::Matrix<double, 7, 1> err = PoseGraph::relativeError(S_i_j, S_W_i, S_W_j);
    const EdgeResidual r = graph.edgeResidual(e);
    EXPECT_NEAR(r.rotation_rad, err.head<3>().norm(), 1e-9);
    EXPECT_NEAR(r.translation, err.segment<3>(3).norm(), 1e-9);
    EXPECT_NEAR(r.log_scale, std::abs(err[6]), 1e-12);
    const PoseGraphConfig& c = graph.config();
    const double whitened =
        std::sqrt(err.head<3>().squaredNorm() / std::pow(c.rotation_sigma_rad, 2) +
                  err.segment<3>(3).squaredNorm() / std::pow(c.translation_sigma, 2) +
                  err[6] * err[6] / std::pow(c.log_scale_sigma, 2));
    EXPECT_NEAR(r.whitened, whitened, 1e-6 * whitened);
  }
  // Zero exactly where S_W_i * S_i_j == S_W_j.
  const Sim3 S_W_i = makeSim3(Eigen::Vector3d(0.2, -0.4, 1.0), Eigen::Vector3d(1, 2, 3), 0.7);
  const Sim3 S_i_j = makeSim3(Eigen::Vector3d(-0.3, 0.1, 0.2), Eigen::Vector3d(-1, 0, 2), 1.6);
  EXPECT_LT(PoseGraph::relativeError(S_i_j, S_W_i, S_W_i * S_i_j).norm(), 1e-12);
}

TEST(PoseGraph, OdometryOnlyGraphLeavesThePosesUnchanged) {
  const LoopScene scene(50);
  PoseGraph graph = chainGraph(scene);
  const PoseGraphReport report = graph.optimise();
  EXPECT_TRUE(report.converged) << report.message;
  EXPECT_LT(report.final_cost, 1e-12);
  ASSERT_EQ(report.edge_residuals.size(), 49u);
  for (std::size_t i = 0; i < scene.chained.size(); ++i) {
    expectSim3Near(graph.pose(static_cast<NodeId>(i)), scene.chained[i], 1e-9);
    expectSim3Near(graph.correction(static_cast<NodeId>(i)), Sim3::identity(), 1e-9);
  }
}

TEST(PoseGraph, OneTrueLoopRemovesMostOfTheDrift) {
  const LoopScene scene(50);
  PoseGraph graph = chainGraph(scene);
  const double ate_before = ate(scene.chained, scene);
  const double end_before = positionError(scene.chained.back(), scene.truth.back());
  const double end_rot_before =
      geometry::rotationDistance(scene.chained.back().R, scene.truth.back().R);
  const double end_scale_before =
      std::abs(std::log(scene.chained.back().scale / scene.truth.back().scale));
  ASSERT_GT(end_before, 1.0) << "the synthetic drift should be large";

  const EdgeId loop = graph.addLoopEdge(49, 0, scene.trueRelative(49, 0));
  // Far outside the Cauchy core at the start: the solve must still close it.
  const double loop_before = graph.edgeResidual(loop).whitened;
  EXPECT_GT(loop_before, 80.0);
  const PoseGraphReport report = graph.optimise();
  EXPECT_TRUE(report.converged) << report.message;
  EXPECT_GT(report.iterations, 0);
  EXPECT_LT(report.final_cost, report.initial_cost);
  EXPECT_EQ(report.num_nodes, 50);
  EXPECT_EQ(report.num_edges, 50);
  EXPECT_GT(report.time_ms, 0.0);
  EXPECT_GT(report.solver_ms, 0.0);
  EXPECT_LE(report.solver_ms, report.time_ms);

  const Sim3 end = graph.pose(49);
  const double end_after = positionError(end, scene.truth.back());
  const double end_rot_after = geometry::rotationDistance(end.R, scene.truth.back().R);
  const double end_scale_after = std::abs(std::log(end.scale / scene.truth.back().scale));
  EXPECT_LT(end_after, end_before / 5) << end_before << " m -> " << end_after << " m";
  EXPECT_LT(end_rot_after, end_rot_before / 5);
  EXPECT_LT(end_scale_after, end_scale_before / 5);
  const double ate_after = ate(graph, scene);
  EXPECT_LT(ate_after, ate_before / 3) << ate_before << " m -> " << ate_after << " m";
  // The loop was honest: after the solve it agrees with the odometry (a few sigmas at most).
  EXPECT_LT(graph.edgeResidual(loop).whitened, 3.0);
}

struct WrongLoopResult {
  double ate_m = 0.0;
  double wrong_whitened = 0.0;
  double true_whitened = 0.0;
};

WrongLoopResult solveWithWrongLoop(const LoopScene& scene, RobustLoss loss) {
  PoseGraphConfig config;
  config.loop_loss = loss;
  PoseGraph graph = chainGraph(scene, config);
  const EdgeId good = graph.addLoopEdge(49, 0, scene.trueRelative(49, 0));
  // Node 25 is across the circle (10 m away); this loop claims it is 0.3 m from node 0.
  const EdgeId wrong = graph.addLoopEdge(
      25, 0, makeSim3(Eigen::Vector3d(0.0, 0.0, 0.3), Eigen::Vector3d(0.3, 0.0, 0.0), 1.0));
  const PoseGraphReport report = graph.optimise();
  EXPECT_EQ(report.edge_residuals.size(), 51u);
  WrongLoopResult result;
  result.ate_m = ate(graph, scene);
  result.wrong_whitened = graph.edgeResidual(wrong).whitened;
  result.true_whitened = graph.edgeResidual(good).whitened;
  for (const EdgeResidual& r : report.edge_residuals) {
    if (r.edge == wrong) {
      EXPECT_DOUBLE_EQ(r.whitened, result.wrong_whitened);
    }
  }
  return result;
}

TEST(PoseGraph, RobustLossContainsAWrongLoopAndLeavesItsResidualLarge) {
  const LoopScene scene(50);
  PoseGraph reference = chainGraph(scene);
  reference.addLoopEdge(49, 0, scene.trueRelative(49, 0));
  reference.optimise();
  const double ate_true_only = ate(reference, scene);

  const WrongLoopResult l2 = solveWithWrongLoop(scene, RobustLoss::kL2);
  const WrongLoopResult cauchy = solveWithWrongLoop(scene, RobustLoss::kCauchy);
  const WrongLoopResult huber = solveWithWrongLoop(scene, RobustLoss::kHuber);
  // Plain least squares bends the circle towards the wrong loop; Cauchy barely notices it.
  EXPECT_GT(l2.ate_m, 5 * cauchy.ate_m) << "l2 " << l2.ate_m << " m, cauchy " << cauchy.ate_m;
  EXPECT_LT(cauchy.ate_m, 2 * ate_true_only)
      << "cauchy " << cauchy.ate_m << " m, true loop only " << ate_true_only << " m";
  EXPECT_LT(huber.ate_m, l2.ate_m);
  // Detectable: the wrong loop's residual stays large, the true one's small.
  EXPECT_GT(cauchy.wrong_whitened, 50.0);
  EXPECT_LT(cauchy.true_whitened, 3.0);
  EXPECT_GT(cauchy.wrong_whitened, 20 * cauchy.true_whitened);
}

TEST(PoseGraph, RemovingARejectedLoopRestoresTheTrueSolution) {
  const LoopScene scene(50);
  PoseGraph reference = chainGraph(scene);
  reference.addLoopEdge(49, 0, scene.trueRelative(49, 0));
  reference.optimise();

  PoseGraphConfig config;
  config.loop_loss = RobustLoss::kL2;  // the worst case: the wrong loop bent the graph
  PoseGraph graph = chainGraph(scene, config);
  graph.addLoopEdge(49, 0, scene.trueRelative(49, 0));
  const EdgeId wrong = graph.addLoopEdge(
      25, 0, makeSim3(Eigen::Vector3d::Zero(), Eigen::Vector3d(0.3, 0.0, 0.0), 1.0));
  graph.optimise();
  EXPECT_GT(ate(graph, scene), 2 * ate(reference, scene));
  graph.removeEdge(wrong);
  EXPECT_FALSE(graph.hasEdge(wrong));
  EXPECT_EQ(graph.numEdges(), 50u);
  const PoseGraphReport report = graph.optimise();
  EXPECT_TRUE(report.converged) << report.message;
  EXPECT_EQ(report.edge_residuals.size(), 50u);
  for (NodeId i = 0; i < 50; ++i) expectSim3Near(graph.pose(i), reference.pose(i), 1e-3);
  EXPECT_THROW(graph.removeEdge(wrong), Error);
}

TEST(PoseGraph, WarmStartContinuesFromTheLastSolution) {
  // Two laps: the first closes at node 49; then 30 more windows arrive and close on node 29.
  const int n = 80;
  const LoopScene scene(n, 50);
  const std::vector<Sim3>& chained = scene.chained;
  const std::vector<Sim3>& odometry = scene.odometry;
  const std::vector<Sim3>& truth = scene.truth;

  PoseGraph graph;
  for (int i = 0; i < 50; ++i) graph.addNode(i, chained[i]);
  for (int i = 0; i < 49; ++i) graph.addOdometryEdge(i, i + 1, odometry[i]);
  graph.addLoopEdge(49, 0, truth[49].inverse() * truth[0]);
  const PoseGraphReport first = graph.optimise();
  ASSERT_TRUE(first.converged) << first.message;

  // Re-solving the same graph starts where the last solve stopped.
  const PoseGraphReport again = graph.optimise();
  EXPECT_NEAR(again.initial_cost, first.final_cost, 1e-9 * (1 + first.final_cost));
  EXPECT_LE(again.iterations, 1);

  // New windows arrive in the pipeline's drifted frame; their odometry edge starts them in the
  // corrected one, behind the last corrected node.
  const Sim3 correction = graph.correction(49);
  EXPECT_GT(positionError(correction * chained[49], chained[49]), 0.5);
  for (int i = 50; i < n; ++i) {
    graph.addNode(i, chained[i]);
    expectSim3Near(graph.pose(i), chained[i], 1e-12);
    graph.addOdometryEdge(i - 1, i, odometry[i - 1]);
    expectSim3Near(graph.pose(i), correction * chained[i], 1e-9);
    expectSim3Near(graph.correction(i), correction, 1e-9);
    expectSim3Near(graph.initialPose(i), chained[i], 1e-12);
  }
  graph.addLoopEdge(79, 29, truth[79].inverse() * truth[29]);
  std::vector<Sim3> before_warm;
  for (NodeId i = 0; i < n; ++i) before_warm.push_back(graph.pose(i));
  const PoseGraphReport warm = graph.optimise();
  ASSERT_TRUE(warm.converged) << warm.message;

  // The same graph solved from scratch (raw chained poses).
  PoseGraph cold;
  for (int i = 0; i < n; ++i) cold.addNode(i, chained[i]);
  for (int i = 0; i + 1 < n; ++i) cold.addOdometryEdge(i, i + 1, odometry[i]);
  cold.addLoopEdge(49, 0, truth[49].inverse() * truth[0]);
  cold.addLoopEdge(79, 29, truth[79].inverse() * truth[29]);
  const PoseGraphReport scratch = cold.optimise();
  ASSERT_TRUE(scratch.converged) << scratch.message;

  EXPECT_LT(warm.initial_cost, scratch.initial_cost);
  EXPECT_LE(warm.iterations, scratch.iterations);
  // The warm solve starts near its answer: the nodes travel far less than from scratch.
  double warm_travel = 0.0, cold_travel = 0.0;
  for (NodeId i = 0; i < n; ++i) {
    expectSim3Near(graph.pose(i), cold.pose(i), 1e-3);
    warm_travel = std::max(warm_travel, positionError(graph.pose(i), before_warm[i]));
    cold_travel = std::max(cold_travel, positionError(cold.pose(i), chained[i]));
  }
  EXPECT_LT(warm_travel, 0.5 * cold_travel) << warm_travel << " m vs " << cold_travel << " m";
}

TEST(PoseGraph, EachSegmentKeepsItsGaugeNode) {
  const LoopScene scene(50);
  PoseGraph graph = chainGraph(scene);
  graph.addLoopEdge(49, 0, scene.trueRelative(49, 0));
  // A second segment (after a reset): three nodes, far from the first, a noisy chain.
  const Sim3 a = makeSim3(Eigen::Vector3d(0, 0, 1), Eigen::Vector3d(100, 0, 0), 2.0);
  const Sim3 step = makeSim3(Eigen::Vector3d(0.1, 0, 0), Eigen::Vector3d(1, 0, 0), 1.1);
  graph.addNode(100, a);
  graph.addNode(101, a * step);
  graph.addNode(102, a * step * step);
  graph.addOdometryEdge(100, 101, step);
  graph.addOdometryEdge(101, 102, step);
  graph.addLoopEdge(102, 100, step.inverse());  // inconsistent on purpose: the segment moves
  graph.addNode(200, a);                        // no edge: left alone

  const PoseGraphReport report = graph.optimise();
  EXPECT_EQ(report.fixed_nodes, (std::vector<NodeId>{0, 100}));
  EXPECT_EQ(report.num_nodes, 53);
  expectSim3Near(graph.pose(0), scene.chained[0], 1e-12);
  expectSim3Near(graph.pose(100), a, 1e-12);
  EXPECT_GT(positionError(graph.pose(102), a * step * step), 1e-3);
  expectSim3Near(graph.pose(200), a, 1e-12);

  // An explicit fixed node takes over the gauge of its segment.
  PoseGraph pinned = chainGraph(scene);
  pinned.addLoopEdge(49, 0, scene.trueRelative(49, 0));
  pinned.setFixed(49);
  const PoseGraphReport pinned_report = pinned.optimise();
  EXPECT_EQ(pinned_report.fixed_nodes, (std::vector<NodeId>{49}));
  expectSim3Near(pinned.pose(49), scene.chained[49], 1e-12);
  EXPECT_GT(positionError(pinned.pose(0), scene.chained[0]), 0.1);
  pinned.setFixed(49, false);
  EXPECT_EQ(pinned.optimise().fixed_nodes, (std::vector<NodeId>{0}));
}

template <typename F>
void expectErrorMentioning(F&& f, const std::vector<std::string>& words) {
  try {
    f();
    ADD_FAILURE() << "expected carve::Error";
  } catch (const Error& e) {
    for (const std::string& w : words) {
      EXPECT_NE(std::string(e.what()).find(w), std::string::npos) << e.what() << " lacks " << w;
    }
  }
}

TEST(PoseGraph, BadInputIsNamed) {
  PoseGraph graph;
  graph.addNode(1, Sim3::identity());
  graph.addNode(2, Sim3::identity());
  Sim3 nan = Sim3::identity();
  nan.t.x() = std::nan("");
  Sim3 zero_scale = Sim3::identity();
  zero_scale.scale = 0.0;
  Sim3 sheared = Sim3::identity();
  sheared.R(0, 1) = 0.2;
  expectErrorMentioning([&] { graph.addNode(7, nan); }, {"node 7", "finite"});
  expectErrorMentioning([&] { graph.addNode(8, zero_scale); }, {"node 8", "scale > 0", "0"});
  expectErrorMentioning([&] { graph.addNode(9, sheared); }, {"node 9", "rotation"});
  expectErrorMentioning([&] { graph.addNode(1, Sim3::identity()); }, {"node 1", "exists"});
  expectErrorMentioning([&] { graph.addOdometryEdge(1, 99, Sim3::identity()); },
                        {"odometry edge 1 -> 99", "node 99"});
  expectErrorMentioning([&] { graph.addLoopEdge(1, 2, zero_scale); },
                        {"loop edge 1 -> 2", "scale > 0"});
  expectErrorMentioning([&] { graph.addLoopEdge(2, 1, nan); }, {"loop edge 2 -> 1", "finite"});
  expectErrorMentioning([&] { graph.addLoopEdge(1, 2, Sim3::identity(), -1.0); }, {"weight", "-1"});
  expectErrorMentioning([&] { graph.addLoopEdge(1, 1, Sim3::identity()); }, {"two different"});
  expectErrorMentioning([&] { graph.removeEdge(5); }, {"edge 5"});
  expectErrorMentioning([&] { graph.pose(42); }, {"pose", "node 42"});
  expectErrorMentioning([&] { graph.setFixed(43); }, {"setFixed", "node 43"});
  EXPECT_EQ(graph.numEdges(), 0u);

  PoseGraphConfig config;
  EXPECT_EQ(config.validate(), "");
  config.translation_sigma = 0.0;
  EXPECT_NE(config.validate().find("translation_sigma"), std::string::npos);
  expectErrorMentioning([&] { PoseGraph bad(config); }, {"translation_sigma"});
  config = PoseGraphConfig{};
  config.loop_loss_scale = std::nan("");
  EXPECT_NE(config.validate().find("loop_loss_scale"), std::string::npos);
  config = PoseGraphConfig{};
  config.max_iterations = 0;
  EXPECT_NE(config.validate().find("max_iterations"), std::string::npos);
  config = PoseGraphConfig{};
  config.linear_solver = "magic";
  EXPECT_NE(config.validate().find("magic"), std::string::npos);
  config.linear_solver = "DENSE_QR";
  EXPECT_EQ(config.validate(), "");
}

TEST(PoseGraph, EveryLossAndSolverFindsTheSameLoopSolution) {
  const LoopScene scene(30);
  PoseGraph reference = chainGraph(scene);
  reference.addLoopEdge(29, 0, scene.trueRelative(29, 0));
  reference.optimise();
  for (const auto& [name, loss] : geometry::robustLossNames()) {
    for (const std::string solver : {"sparse_normal_cholesky", "dense_qr"}) {
      PoseGraphConfig config;
      config.loop_loss = loss;
      config.loop_loss_scale = 100.0;  // the true loop stays inside every kernel's core
      config.linear_solver = solver;
      PoseGraph graph = chainGraph(scene, config);
      graph.addLoopEdge(29, 0, scene.trueRelative(29, 0));
      const PoseGraphReport report = graph.optimise();
      EXPECT_TRUE(report.converged) << name << " " << solver << ": " << report.message;
      // Every loss is ~quadratic at the solution's small loop residual.
      EXPECT_LT(positionError(graph.pose(29), reference.pose(29)), 0.05) << name << " " << solver;
    }
  }
}

}  // namespace
}  // namespace carve::loop
