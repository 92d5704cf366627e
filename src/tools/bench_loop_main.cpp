// carve_bench_loop: Sim(3) pose-graph optimisation time vs graph size, on synthetic graphs: a
// helix of windows (50 per turn) whose odometry drifts (a rotation and a scale error per window,
// random-walking when chained), and a loop edge every --loop-every windows back to the same place
// one turn before. Last stdout line: one JSON object.
//
//   scripts/carve bench loop [--sizes 100,1000,10000] [--loop-every 50] [--loss cauchy]
//                            [--dense-max 100] [--threads 1] [--seed 1]
//   scripts/carve bench loop --revisits DATASET_SPEC [--naive-max 60]
//
// --revisits: the revisit detector on every frame of a dataset as a keyframe (use the spec's
// stride=N): descriptor time per keyframe, detection (ranking + geometric checks) per keyframe,
// time per check, and accepted revisits; the baseline in the same run is the naive search, the
// geometric check against every earlier keyframe, on the first --naive-max keyframes.
//
// Per size, three solves of the same graph:
//   live   the graph grown as a live run grows it: every --loop-every windows the new windows
//          (which their odometry edges start in the corrected frame) and their loop arrive and
//          optimise() runs, warm started from the last solution. The time of the last solve (at the
//          full size) is what the loop thread pays per loop at that size; the mean over all solves
//          is also given.
//   batch  the whole graph solved once from the raw chained odometry (sparse normal Cholesky):
//          the worst case, every node far from its answer (an offline re-solve, a re-level).
//   dense  batch again with dense normal Cholesky, the baseline that ignores the graph's
//          sparsity (only up to --dense-max windows: it grows as n^3; 1,000 windows take
//          minutes per solve).
// The ATE (camera centres vs the truth, gauge node 0 at its true pose) shows that live and
// batch reach the same solution and how far the raw chain had drifted. The loops tie each turn
// to the one before, not to the truth, so the corrected trajectory still random-walks slowly
// from turn to turn.

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <ctime>
#include <iostream>
#include <memory>
#include <optional>
#include <random>
#include <sstream>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "carve_ros/core/common/error.h"
#include "carve_ros/core/dataset/dataset.h"
#include "carve_ros/core/geometry/rotation.h"
#include "carve_ros/core/loop/pose_graph.h"
#include "carve_ros/core/loop/revisit_detector.h"

namespace {

using carve::geometry::Sim3;
using carve::loop::NodeId;
using carve::loop::PoseGraph;
using carve::loop::PoseGraphConfig;
using carve::loop::PoseGraphReport;

constexpr double kPi = 3.14159265358979323846;
constexpr int kPerTurn = 50;

double threadCpuMs() {
  timespec ts{};
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
  return ts.tv_sec * 1e3 + ts.tv_nsec * 1e-6;
}

Sim3 makeSim3(const Eigen::Vector3d& axis_angle, const Eigen::Vector3d& t, double scale) {
  Sim3 S;
  S.R = carve::geometry::rotationFromAxisAngle(axis_angle);
  S.t = t;
  S.scale = scale;
  return S;
}

struct Scene {
  std::vector<Sim3> truth, odometry, chained;
  std::vector<std::pair<int, int>> loops;  // (later, earlier)
  std::vector<Sim3> loop_measured;
};

Scene makeScene(int n, int loop_every, unsigned seed) {
  Scene s;
  std::mt19937 rng(seed);
  std::normal_distribution<double> noise(0.0, 1.0);
  for (int i = 0; i < n; ++i) {
    const double a = 2.0 * kPi * i / kPerTurn;
    s.truth.push_back(makeSim3(Eigen::Vector3d(0.1 * std::sin(3 * a), 0.05, a + kPi / 2),
                               Eigen::Vector3d(5 * std::cos(a), 5 * std::sin(a),
                                               0.3 * std::sin(2 * a) + 0.2 * i / kPerTurn),
                               std::exp(0.2 * std::sin(3 * a))));
  }
  // Each window's alignment errs as a network window does (the ground-truth engine's drift
  // keys): a rotation of 0.3 deg about an axis drawn per window, a scale off by 0.5 % with a
  // sign drawn per window, plus noise. Chained, the errors random-walk.
  std::uniform_int_distribution<int> coin(0, 1);
  s.chained.push_back(s.truth[0]);
  for (int i = 0; i + 1 < n; ++i) {
    const Eigen::Vector3d axis = Eigen::Vector3d(noise(rng), noise(rng), noise(rng)).normalized();
    const double sign = coin(rng) == 0 ? -1.0 : 1.0;
    const Sim3 drift = makeSim3(
        axis * (0.3 * kPi / 180) + 0.001 * Eigen::Vector3d(noise(rng), noise(rng), noise(rng)),
        0.005 * Eigen::Vector3d(noise(rng), noise(rng), noise(rng)),
        std::exp(sign * 0.005 + 0.001 * noise(rng)));
    s.odometry.push_back(s.truth[i].inverse() * s.truth[i + 1] * drift);
    s.chained.push_back(s.chained.back() * s.odometry.back());
  }
  // A loop every loop_every windows, to the window one turn (same place) before, measured with
  // the same noise as the odometry.
  for (int j = kPerTurn; j < n; j += loop_every) {
    const int i = j - kPerTurn;
    const Sim3 err = makeSim3(0.001 * Eigen::Vector3d(noise(rng), noise(rng), noise(rng)),
                              0.005 * Eigen::Vector3d(noise(rng), noise(rng), noise(rng)),
                              std::exp(0.001 * noise(rng)));
    s.loops.emplace_back(j, i);
    s.loop_measured.push_back(s.truth[j].inverse() * s.truth[i] * err);
  }
  return s;
}

double ate(const std::vector<Sim3>& poses, const Scene& s) {
  double sum = 0.0;
  for (std::size_t i = 0; i < poses.size(); ++i) sum += (poses[i].t - s.truth[i].t).squaredNorm();
  return std::sqrt(sum / poses.size());
}

std::vector<Sim3> poses(const PoseGraph& g) {
  std::vector<Sim3> out;
  for (const NodeId id : g.nodeIds()) out.push_back(g.pose(id));
  return out;
}

struct Timed {
  PoseGraphReport report;
  double cpu_ms = 0.0;
};

Timed timedOptimise(PoseGraph& g) {
  const double c0 = threadCpuMs();
  Timed t;
  t.report = g.optimise();
  t.cpu_ms = threadCpuMs() - c0;
  return t;
}

nlohmann::json solveJson(const Timed& t, double ate_m) {
  return {{"ms", t.report.time_ms},
          {"solver_ms", t.report.solver_ms},
          {"cpu_ms", t.cpu_ms},
          {"iterations", t.report.iterations},
          {"converged", t.report.converged},
          {"initial_cost", t.report.initial_cost},
          {"final_cost", t.report.final_cost},
          {"ate_m", ate_m}};
}

// The whole graph, nodes at the raw chained poses.
PoseGraph batchGraph(const Scene& s, const PoseGraphConfig& config) {
  PoseGraph g(config);
  for (std::size_t i = 0; i < s.chained.size(); ++i)
    g.addNode(static_cast<NodeId>(i), s.chained[i]);
  for (std::size_t i = 0; i < s.odometry.size(); ++i) {
    g.addOdometryEdge(static_cast<NodeId>(i), static_cast<NodeId>(i + 1), s.odometry[i]);
  }
  for (std::size_t k = 0; k < s.loops.size(); ++k) {
    g.addLoopEdge(s.loops[k].first, s.loops[k].second, s.loop_measured[k]);
  }
  return g;
}

std::vector<int> parseSizes(const std::string& text) {
  std::vector<int> sizes;
  std::stringstream ss(text);
  std::string item;
  while (std::getline(ss, item, ',')) {
    const int n = std::stoi(item);
    if (n < 2) throw carve::Error("carve_bench_loop: --sizes: expected sizes >= 2, got " + item);
    sizes.push_back(n);
  }
  if (sizes.empty()) throw carve::Error("carve_bench_loop: --sizes: expected a list, got none");
  return sizes;
}

double median(std::vector<double> v) {
  if (v.empty()) return 0.0;
  std::sort(v.begin(), v.end());
  return v[v.size() / 2];
}

int runRevisits(const std::string& spec, int naive_max) {
  using carve::loop::RevisitConfig;
  const std::unique_ptr<carve::dataset::Dataset> dataset = carve::dataset::openDataset(spec);
  const RevisitConfig config;
  std::optional<carve::geometry::PinholeCamera> camera;
  if (dataset->size() > 0) camera = dataset->frame(0).ground_truth.camera;
  carve::loop::RevisitDetector detector(config, camera);
  const carve::loop::KeyframeDescriptorExtractor extractor(config.descriptor);
  std::vector<carve::loop::KeyframeFeatures> naive_features;
  std::vector<double> descriptor_ms, detect_ms, check_ms, naive_ms;
  int accepted = 0;
  for (std::size_t i = 0; i < dataset->size(); ++i) {
    const carve::Frame frame = dataset->frame(i);
    const double start = threadCpuMs();
    const carve::loop::RevisitResult result =
        detector.addAndDetect(static_cast<std::int64_t>(i), frame.stamp_ns, frame.rgb);
    detect_ms.push_back(threadCpuMs() - start);
    descriptor_ms.push_back(detector.lastDescriptorTime_s() * 1e3);
    accepted += static_cast<int>(result.accepted.size());
    for (const auto* list : {&result.accepted, &result.rejected}) {
      for (const auto& c : *list) check_ms.push_back(c.check_time_s * 1e3);
    }
    if (static_cast<int>(i) < naive_max) {
      // The naive search: the geometric check against every earlier keyframe.
      const double naive_start = threadCpuMs();
      carve::loop::KeyframeFeatures features = extractor.compute(frame.rgb).features;
      for (const auto& earlier : naive_features) {
        carve::loop::checkGeometry(features, earlier, config, camera);
      }
      naive_ms.push_back(threadCpuMs() - naive_start);
      naive_features.push_back(std::move(features));
    }
  }
  const std::size_t n_naive = naive_ms.size();
  const double detect_first = n_naive ? [&] {
    double sum = 0.0;
    for (std::size_t i = 0; i < n_naive; ++i) sum += detect_ms[i];
    return sum / n_naive;
  }() : 0.0;
  const double naive_mean = n_naive ? [&] {
    double sum = 0.0;
    for (double v : naive_ms) sum += v;
    return sum / n_naive;
  }() : 0.0;
  std::printf("%s: %zu keyframes, %d revisits accepted\n", dataset->description().c_str(),
              dataset->size(), accepted);
  std::printf(
      "descriptor %.2f ms (median, the calling thread's CPU), detection %.2f ms per keyframe, %.2f "
      "ms per check "
      "(%zu checks)\n",
      median(descriptor_ms), median(detect_ms), median(check_ms), check_ms.size());
  std::printf(
      "first %zu keyframes: detector %.1f ms per keyframe vs naive all-pairs check %.1f ms "
      "(%.1fx)\n",
      n_naive, detect_first, naive_mean, detect_first > 0 ? naive_mean / detect_first : 0.0);
  nlohmann::json j;
  j["bench"] = "loop_revisits";
  j["dataset"] = dataset->description();
  j["keyframes"] = dataset->size();
  j["accepted"] = accepted;
  j["descriptor_ms"] = median(descriptor_ms);
  j["detect_ms"] = median(detect_ms);
  j["check_ms"] = median(check_ms);
  j["checks"] = check_ms.size();
  j["memory_bytes"] = detector.memoryBytes();
  j["naive"] = {
      {"keyframes", n_naive}, {"detector_ms", detect_first}, {"all_pairs_ms", naive_mean}};
  std::printf("%s\n", j.dump().c_str());
  return 0;
}

int run(int argc, char** argv) {
  for (int i = 1; i + 1 < argc; ++i) {
    if (std::string(argv[i]) == "--revisits") {
      int naive_max = 60;
      for (int k = 1; k + 1 < argc; ++k) {
        if (std::string(argv[k]) == "--naive-max") naive_max = std::stoi(argv[k + 1]);
      }
      return runRevisits(argv[i + 1], naive_max);
    }
  }
  std::string sizes_text = "100,1000,10000", loss = "cauchy";
  int loop_every = 50, dense_max = 100, threads = 1;
  unsigned seed = 1;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    const auto value = [&]() -> std::string {
      if (i + 1 >= argc) throw carve::Error("carve_bench_loop: " + a + " needs a value");
      return argv[++i];
    };
    if (a == "--sizes") {
      sizes_text = value();
    } else if (a == "--loop-every") {
      loop_every = std::stoi(value());
    } else if (a == "--loss") {
      loss = value();
    } else if (a == "--dense-max") {
      dense_max = std::stoi(value());
    } else if (a == "--threads") {
      threads = std::stoi(value());
    } else if (a == "--seed") {
      seed = static_cast<unsigned>(std::stoul(value()));
    } else if (a == "-h" || a == "--help") {
      std::cout << "usage: carve_bench_loop [--sizes 100,1000,10000] [--loop-every 50] "
                   "[--loss cauchy] [--dense-max 100] [--threads 1] [--seed 1]\n"
                   "       carve_bench_loop --revisits DATASET_SPEC [--naive-max 60]\n";
      return 0;
    } else {
      throw carve::Error("carve_bench_loop: unknown option '" + a + "'");
    }
  }
  if (loop_every < 1) throw carve::Error("carve_bench_loop: --loop-every: expected >= 1");
  const std::vector<int> sizes = parseSizes(sizes_text);
  PoseGraphConfig config;
  config.loop_loss = carve::geometry::robustLossFromName(loss);
  config.num_threads = threads;
  PoseGraphConfig dense_config = config;
  dense_config.linear_solver = "dense_normal_cholesky";

  nlohmann::json j_sizes = nlohmann::json::array();
  std::printf("%8s %6s | %9s %5s %8s | %9s %5s %8s %9s | %9s %5s | %8s\n", "windows", "loops",
              "live ms", "iter", "ATE m", "batch ms", "iter", "ATE m", "raw ATE", "dense ms",
              "iter", "live all");
  for (const int n : sizes) {
    const Scene s = makeScene(n, loop_every, seed);

    // Live: grow the graph, solving at every loop, warm started.
    PoseGraph live(config);
    Timed last;  // the last solve a loop triggered
    double live_total_ms = 0.0;
    int solves = 0;
    std::size_t next_loop = 0;
    for (int i = 0; i < n; ++i) {
      live.addNode(i, s.chained[i]);  // an odometry edge starts it in the corrected frame
      if (i > 0) live.addOdometryEdge(i - 1, i, s.odometry[i - 1]);
      if (next_loop < s.loops.size() && s.loops[next_loop].first == i) {
        live.addLoopEdge(i, s.loops[next_loop].second, s.loop_measured[next_loop]);
        ++next_loop;
        last = timedOptimise(live);
        live_total_ms += last.report.time_ms;
        ++solves;
      }
    }
    live.optimise();  // the windows after the last loop (consistent: no iteration), for the ATE
    const double live_ate = ate(poses(live), s);

    PoseGraph batch = batchGraph(s, config);
    const Timed batch_t = timedOptimise(batch);
    const double batch_ate = ate(poses(batch), s);

    nlohmann::json dense_json = nullptr;
    double dense_ms = NAN;
    int dense_it = -1;
    if (n <= dense_max) {
      PoseGraph dense = batchGraph(s, dense_config);
      const Timed dense_t = timedOptimise(dense);
      dense_json = solveJson(dense_t, ate(poses(dense), s));
      dense_ms = dense_t.report.time_ms;
      dense_it = dense_t.report.iterations;
    }
    const double raw_ate = ate(s.chained, s);
    std::printf("%8d %6zu | %9.2f %5d %8.3f | %9.2f %5d %8.3f %9.3f | %9.2f %5d | %8.1f\n", n,
                s.loops.size(), last.report.time_ms, last.report.iterations, live_ate,
                batch_t.report.time_ms, batch_t.report.iterations, batch_ate, raw_ate, dense_ms,
                dense_it, live_total_ms);
    std::fflush(stdout);

    nlohmann::json live_json = solveJson(last, live_ate);
    live_json["solves"] = solves;
    live_json["mean_ms"] = solves > 0 ? live_total_ms / solves : 0.0;
    live_json["total_ms"] = live_total_ms;
    j_sizes.push_back({{"windows", n},
                       {"loops", s.loops.size()},
                       {"edges", live.numEdges()},
                       {"raw_ate_m", raw_ate},
                       {"live", live_json},
                       {"batch", solveJson(batch_t, batch_ate)},
                       {"dense", dense_json}});
  }
  nlohmann::json j;
  j["bench"] = "loop";
  j["solver"] = config.linear_solver;
  j["baseline_solver"] = dense_config.linear_solver;
  j["loop_loss"] = loss;
  j["loop_every"] = loop_every;
  j["threads"] = threads;
  j["sizes"] = j_sizes;
  std::printf("%s\n", j.dump().c_str());
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  try {
    return run(argc, argv);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "carve_bench_loop: %s\n", e.what());
    return 1;
  }
}
