// carve_render_sim: renders the built-in scene into a folder a person can look at.
//
//   carve_render_sim --out DIR [--options "frames=30,width=640,height=480,..."]
//   carve_render_sim --options "frames=10"           (no --out: render and time only)
//
// DIR gets rgb/NNNNNN.png (8-bit RGB), depth/NNNNNN.png (16-bit millimetres, 0 = invalid,
// REP 118), groundtruth.txt (TUM: stamp tx ty tz qx qy qz qw, optical frame to world),
// intrinsics.txt (fx fy cx cy width height), with distortion=... distortion.txt (model and D,
// CameraInfo order) and options.txt. Prints a JSON summary line last.

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <string>

#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "carve_ros/core/common/error.h"
#include "carve_ros/core/sim/sim_dataset.h"

namespace {

void usage() {
  std::cerr << "usage: carve_render_sim [--out DIR] [--options KEY=VALUE,...]\n"
               "options: "
            << carve::sim::SimOptions::validKeys() << "\n";
}

cv::Mat depthToMillimetres(const cv::Mat& depth_m) {
  cv::Mat mm(depth_m.size(), CV_16UC1);
  for (int v = 0; v < depth_m.rows; ++v) {
    const float* in = depth_m.ptr<float>(v);
    auto* out = mm.ptr<std::uint16_t>(v);
    for (int u = 0; u < depth_m.cols; ++u) {
      const float d = in[u];
      out[u] = std::isfinite(d) && d > 0.0f
                   ? static_cast<std::uint16_t>(std::min(65535.0f, std::round(d * 1000.0f)))
                   : 0;
    }
  }
  return mm;
}

int run(int argc, char** argv) {
  std::string out_dir, options;
  for (int i = 1; i < argc; ++i) {
    const std::string arg = argv[i];
    if ((arg == "--out" || arg == "--options") && i + 1 < argc) {
      (arg == "--out" ? out_dir : options) = argv[++i];
    } else if (arg == "-h" || arg == "--help") {
      usage();
      return 0;
    } else {
      usage();
      throw carve::Error("carve_render_sim: unexpected argument '" + arg + "'");
    }
  }
  const carve::sim::SimOptions parsed = carve::sim::parseSimOptions(options);
  const auto dataset = carve::sim::makeSimDataset(parsed);
  std::cerr << "rendering " << dataset->description() << "\n";

  namespace fs = std::filesystem;
  std::ofstream trajectory, intrinsics;
  if (!out_dir.empty()) {
    fs::create_directories(fs::path(out_dir) / "rgb");
    fs::create_directories(fs::path(out_dir) / "depth");
    trajectory.open(fs::path(out_dir) / "groundtruth.txt");
    intrinsics.open(fs::path(out_dir) / "intrinsics.txt");
    std::ofstream(fs::path(out_dir) / "options.txt") << parsed.toString() << "\n";
    if (!trajectory || !intrinsics) throw carve::Error("cannot write into '" + out_dir + "'");
    trajectory << "# timestamp tx ty tz qx qy qz qw (camera optical frame to world, z up)\n";
    const auto cam = parsed.camera();
    intrinsics.precision(12);
    intrinsics << "# fx fy cx cy width height\n"
               << cam.fx << " " << cam.fy << " " << cam.cx << " " << cam.cy << " " << cam.width
               << " " << cam.height << "\n";
    const auto lens = parsed.lensDistortion();
    if (lens.model != carve::geometry::LensDistortion::Model::kNone) {
      // CameraInfo's distortion_model and D of the images (K above is the pinhole K = P).
      std::ofstream distortion(fs::path(out_dir) / "distortion.txt");
      distortion.precision(12);
      distortion << "# distortion_model D (OpenCV / CameraInfo order)\n"
                 << carve::geometry::LensDistortion::modelName(lens.model);
      for (const double d : lens.coefficients) distortion << " " << d;
      distortion << "\n";
    }
  }

  double render_s = 0.0;
  for (std::size_t i = 0; i < dataset->size(); ++i) {
    const auto start = std::chrono::steady_clock::now();
    const carve::Frame frame = dataset->frame(i);
    render_s += std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    if (out_dir.empty()) continue;
    char file[32];
    std::snprintf(file, sizeof(file), "%06zu.png", i);
    cv::Mat bgr;
    cv::cvtColor(frame.rgb, bgr, cv::COLOR_RGB2BGR);
    const fs::path rgb_path = fs::path(out_dir) / "rgb" / file;
    const fs::path depth_path = fs::path(out_dir) / "depth" / file;
    if (!cv::imwrite(rgb_path.string(), bgr) ||
        !cv::imwrite(depth_path.string(), depthToMillimetres(frame.ground_truth.depth_m))) {
      throw carve::Error("cannot write '" + rgb_path.string() + "'");
    }
    const Eigen::Isometry3d& T = *frame.ground_truth.T_W_C;
    const Eigen::Quaterniond q(T.linear());
    char line[256];
    std::snprintf(line, sizeof(line), "%.6f %.6f %.6f %.6f %.9f %.9f %.9f %.9f\n",
                  frame.stamp_ns * 1e-9, T.translation().x(), T.translation().y(),
                  T.translation().z(), q.x(), q.y(), q.z(), q.w());
    trajectory << line;
  }
  const double ms_per_frame = 1e3 * render_s / static_cast<double>(dataset->size());
  std::cerr << "rendered " << dataset->size() << " frames, " << ms_per_frame
            << " ms per frame (render only)" << (out_dir.empty() ? "" : ", wrote " + out_dir)
            << "\n";
  nlohmann::json summary = {{"frames", dataset->size()},
                            {"width", parsed.width},
                            {"height", parsed.height},
                            {"render_ms_per_frame", ms_per_frame},
                            {"out", out_dir}};
  std::cout << summary.dump() << std::endl;
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  try {
    return run(argc, argv);
  } catch (const carve::Error& e) {
    std::cerr << "error: " << e.what() << "\n";
    return 2;
  } catch (const std::exception& e) {
    std::cerr << "error: " << e.what() << "\n";
    return 1;
  }
}
