// carve_bench_stream: cost of the non-network part of streaming per window (alignment to the
// global frame + per-frame outputs), on synthetic windows of N frames at 518x392 as the network
// reports them. The engine's own time is excluded. Last stdout line: one JSON object.
//
//   scripts/carve bench stream [--windows 10] [--window 16] [--overlap 4] [--width 518]
//                              [--height 392] [--method median_scale_points]
//                              [--resolution network|original]

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <ctime>
#include <iostream>
#include <random>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "carve_ros/core/common/error.h"
#include "carve_ros/core/geometry/rotation.h"
#include "carve_ros/core/geometry/unprojection.h"
#include "carve_ros/core/stream/pipeline.h"

namespace {

using carve::Frame;
using carve::engine::FramePrediction;
using carve::engine::WindowPrediction;
namespace geometry = carve::geometry;

// CPU time of this thread: robust to other processes sharing the cores.
double threadCpuMs() {
  timespec ts{};
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
  return ts.tv_sec * 1e3 + ts.tv_nsec * 1e-6;
}

// A camera moving through a box room; windows come back in their own frame and scale.
class BoxRoomEngine : public carve::stream::WindowEngine {
 public:
  BoxRoomEngine(int width, int height) : rng_(1) {
    camera_ =
        geometry::PinholeCamera{0.8 * width, 0.8 * width, 0.5 * width, 0.5 * height, width, height};
  }
  Eigen::Isometry3d pose(std::int64_t k) const {
    const double s = 0.05 * static_cast<double>(k);
    Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
    T.translation() = Eigen::Vector3d(1.2 * std::sin(s), 0.3 * std::sin(2.1 * s), 0.2 * s - 1.0);
    T.linear() = geometry::rotationFromAxisAngle(
        Eigen::Vector3d(0.15 * std::sin(1.3 * s), 0.6 * std::sin(0.7 * s), 0.05 * s));
    return T;
  }
  cv::Mat depth(std::int64_t k) const {
    const Eigen::Isometry3d T = pose(k);
    const Eigen::Vector3d lo(-4, -3, -4), hi(4, 3, 12);
    cv::Mat d(camera_.height, camera_.width, CV_32FC1);
    for (int v = 0; v < camera_.height; ++v) {
      for (int u = 0; u < camera_.width; ++u) {
        const Eigen::Vector3d dir = T.linear() * camera_.ray(u, v);
        double t = 1e9;
        for (int a = 0; a < 3; ++a) {
          if (dir[a] > 1e-12) t = std::min(t, (hi[a] - T.translation()[a]) / dir[a]);
          if (dir[a] < -1e-12) t = std::min(t, (lo[a] - T.translation()[a]) / dir[a]);
        }
        d.at<float>(v, u) = static_cast<float>(t);
      }
    }
    return d;
  }
  WindowPrediction predict(const std::vector<Frame>& frames) override {
    const auto start = std::chrono::steady_clock::now();
    const double cpu_start = threadCpuMs();
    std::normal_distribution<double> gauss(0.0, 1.0);
    geometry::Sim3 S_L_W = geometry::Sim3::fromIsometry(pose(frames.front().index).inverse());
    S_L_W.scale = 0.3;
    S_L_W.t *= 0.3;
    WindowPrediction pred;
    pred.engine_name = "box_room";
    for (const Frame& f : frames) {
      FramePrediction p;
      const Eigen::Isometry3d T_L_C = S_L_W.applyToPose(pose(f.index));
      p.T_C_W = geometry::cameraFromWorldFromPose(T_L_C);
      p.camera = camera_;
      p.depth = depth(f.index) * S_L_W.scale;
      cv::Mat noise(p.depth.size(), CV_32FC1);
      cv::randn(noise, 0.0, 0.02);
      p.depth = p.depth.mul(1.0 + noise);
      p.depth_conf = cv::Mat(p.depth.size(), CV_32FC1);
      cv::randu(p.depth_conf, 1.0, 10.0);
      p.world_points = geometry::unprojectDepth(p.depth, camera_, T_L_C);
      p.world_points_conf = p.depth_conf;
      p.preprocess = {640, 484, 518, 392, 518, 392, 0.0, 0.0};
      pred.frames.push_back(p);
    }
    engine_ms_ +=
        std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count();
    engine_cpu_ms_ += threadCpuMs() - cpu_start;
    return pred;
  }
  std::string name() const override { return "box_room"; }
  double takeEngineMs() {
    const double ms = engine_ms_;
    engine_ms_ = 0.0;
    return ms;
  }
  double takeEngineCpuMs() {
    const double ms = engine_cpu_ms_;
    engine_cpu_ms_ = 0.0;
    return ms;
  }

 private:
  geometry::PinholeCamera camera_;
  std::mt19937 rng_;
  double engine_ms_ = 0.0;
  double engine_cpu_ms_ = 0.0;
};

double mean(const std::vector<double>& v) {
  double s = 0.0;
  for (double x : v) s += x;
  return v.empty() ? 0.0 : s / static_cast<double>(v.size());
}

double pct(std::vector<double> v, double p) {
  if (v.empty()) return 0.0;
  std::sort(v.begin(), v.end());
  return v[static_cast<std::size_t>(std::min<double>(v.size() - 1, std::floor(p * v.size())))];
}

int run(int argc, char** argv) {
  int windows = 10, window = 16, overlap = 4, width = 518, height = 392;
  std::string method = "median_scale_points", resolution = "network";
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    const auto value = [&]() -> std::string {
      if (i + 1 >= argc) throw carve::Error("carve_bench_stream: " + a + " needs a value");
      return argv[++i];
    };
    if (a == "--windows")
      windows = std::stoi(value());
    else if (a == "--window")
      window = std::stoi(value());
    else if (a == "--overlap")
      overlap = std::stoi(value());
    else if (a == "--width")
      width = std::stoi(value());
    else if (a == "--height")
      height = std::stoi(value());
    else if (a == "--method")
      method = value();
    else if (a == "--resolution")
      resolution = value();
    else if (a == "-h" || a == "--help") {
      std::cout << "usage: carve_bench_stream [--windows N] [--window N] [--overlap K] [--width W]"
                   " [--height H] [--method NAME] [--resolution network|original]\n";
      return 0;
    } else {
      throw carve::Error("carve_bench_stream: unknown option '" + a + "'");
    }
  }
  carve::stream::PipelineConfig config;
  config.keyframes.min_disparity_px = 0.0;
  config.windows = {window, overlap};
  config.alignment.method = carve::stream::alignMethodFromName(method);
  config.output.resolution = carve::stream::depthResolutionFromName(resolution);
  BoxRoomEngine engine(width, height);
  carve::stream::Pipeline pipeline(config, engine);

  std::vector<double> total_ms, cpu_ms, align_ms, output_ms;
  std::int64_t k = 0;
  int rejected = 0;
  while (static_cast<int>(total_ms.size()) < windows) {
    Frame f;
    f.index = k;
    f.stamp_ns = k * 33'000'000;
    f.rgb = cv::Mat(484, 640, CV_8UC3, cv::Scalar(90, 120, 150));
    ++k;
    const auto start = std::chrono::steady_clock::now();
    const double cpu_start = threadCpuMs();
    const auto results = pipeline.push(std::move(f));
    const double cpu = threadCpuMs() - cpu_start;
    const double wall =
        std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count();
    if (results.empty()) continue;
    const double engine_ms = engine.takeEngineMs();
    cpu_ms.push_back(cpu - engine.takeEngineCpuMs());
    for (const auto& r : results) {
      rejected += r.rejected ? 1 : 0;
      align_ms.push_back(r.alignment_ms);
      output_ms.push_back(r.output_ms);
      std::fprintf(stderr, "window %d: align %.1f ms, outputs %.1f ms (%zu frames)%s\n",
                   r.window_id, r.alignment_ms, r.output_ms, r.frames.size(),
                   r.rejected ? " REJECTED" : "");
    }
    total_ms.push_back(wall - engine_ms);
  }
  // The first window has no alignment; report steady state over the others as well.
  const std::size_t skip = total_ms.size() > 1 ? 1 : 0;
  const std::vector<double> steady(total_ms.begin() + skip, total_ms.end());
  const std::vector<double> steady_cpu(cpu_ms.begin() + skip, cpu_ms.end());
  nlohmann::json j;
  j["window"] = window;
  j["overlap"] = overlap;
  j["width"] = width;
  j["height"] = height;
  j["method"] = method;
  j["resolution"] = resolution;
  j["windows"] = windows;
  j["rejected"] = rejected;
  j["ms_per_window_mean"] = mean(steady);
  j["ms_per_window_p95"] = pct(steady, 0.95);
  j["cpu_ms_per_window_mean"] = mean(steady_cpu);
  j["align_ms_mean"] = mean(std::vector<double>(align_ms.begin() + 1, align_ms.end()));
  j["output_ms_mean"] = mean(output_ms);
  // Without the first window (16 frames out, the output pool and remap tables filled).
  j["output_ms_steady_mean"] = mean(
      std::vector<double>(output_ms.begin() + (output_ms.size() > 1 ? 1 : 0), output_ms.end()));
  std::printf(
      "non-network streaming cost: %.1f ms wall, %.1f ms CPU per window of %d frames at %dx%d\n",
      mean(steady), mean(steady_cpu), window, width, height);
  std::printf("%s\n", j.dump().c_str());
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  try {
    return run(argc, argv);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "carve_bench_stream: %s\n", e.what());
    return 2;
  }
}
