#include "offline_runner.h"

#include <unistd.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iomanip>
#include <iostream>
#include <map>
#include <memory>
#include <sstream>

#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "carve_ros/core/common/error.h"
#include "carve_ros/core/dataset/dataset.h"
#include "carve_ros/core/eval/cloud_metrics.h"
#include "carve_ros/core/eval/overview_image.h"
#include "carve_ros/core/eval/point_cloud.h"
#include "carve_ros/core/eval/trajectory.h"
#include "carve_ros/core/eval/trajectory_metrics.h"
#include "carve_ros/core/mapping/octomap_mapper.h"
#include "carve_ros/core/mapping/point_cloud.h"
#include "carve_ros/core/stream/engine_factory.h"
#include "carve_ros/core/stream/map_alignment.h"
#include "carve_ros/core/stream/pipeline.h"

namespace carve::tools {
namespace fs = std::filesystem;
using json = nlohmann::json;

namespace {

constexpr int kCloudStride = 4;  // pixels between cloud.ply samples
constexpr int kMapStride = 2;    // pixels between map samples
constexpr std::size_t kStripFrames = 4;

// The parity fixture's network ("tiny"): ../shared beside the checkout, or $CARVE_SHARED_DIR.
fs::path tinyFixtureDir() {
  std::vector<fs::path> roots;
  if (const char* env = std::getenv("CARVE_SHARED_DIR")) roots.emplace_back(env);
  roots.emplace_back(fs::path(CARVE_SOURCE_DIR) / ".." / "shared");
  for (const auto& root : roots) {
    const fs::path dir = root / "fixtures" / "vggt_tiny";
    if (fs::exists(dir / "weights.safetensors")) return fs::canonical(dir);
  }
  throw Error(
      "engine 'tiny' needs the parity fixture (fixtures/vggt_tiny) under ../shared or "
      "$CARVE_SHARED_DIR; neither has it");
}

std::pair<std::size_t, std::size_t> parseRange(const std::string& text, std::size_t size) {
  if (text.empty()) return {0, size};
  const auto colon = text.find(':');
  if (colon == std::string::npos) throw Error("--frames '" + text + "': expected A:B");
  const std::string a = text.substr(0, colon), b = text.substr(colon + 1);
  std::size_t begin = a.empty() ? 0 : std::stoul(a);
  std::size_t end = b.empty() ? size : std::stoul(b);
  end = std::min(end, size);
  if (begin >= end)
    throw Error("--frames '" + text + "' selects no frame of " + std::to_string(size));
  return {begin, end};
}

cv::Mat depthToMillimetres(const cv::Mat& depth_m) {
  cv::Mat depth = depth_m.clone();
  cv::patchNaNs(depth, 0.0);
  cv::Mat mm;
  depth.convertTo(mm, CV_16UC1, 1000.0);  // saturates beyond 65.535 m
  return mm;
}

// Points of a depth map in the world frame (stride-th pixels), coloured from rgb when given.
void appendWorldPoints(const cv::Mat& depth, const geometry::PinholeCamera& camera,
                       const cv::Mat& rgb, const Eigen::Isometry3d& T_W_C, int stride,
                       eval::PointCloud* cloud) {
  for (int v = 0; v < depth.rows; v += stride) {
    for (int u = 0; u < depth.cols; u += stride) {
      const float z = depth.at<float>(v, u);
      if (!std::isfinite(z) || z <= 0.0f) continue;
      const Eigen::Vector3d p_C = camera.ray(u, v) * z;
      cloud->points.push_back((T_W_C * p_C).cast<float>());
      if (!rgb.empty()) {
        const cv::Vec3b c = rgb.at<cv::Vec3b>(v * rgb.rows / depth.rows, u * rgb.cols / depth.cols);
        cloud->colors.push_back({c[0], c[1], c[2]});
      }
    }
  }
}

class Progress {
 public:
  Progress(std::size_t total, bool enabled) : total_(total), enabled_(enabled), tty_(isatty(2)) {}
  void update(std::size_t done, std::size_t keyframes, std::size_t windows) {
    if (!enabled_) return;
    const double elapsed = seconds();
    const double rate = done / std::max(1e-6, elapsed);
    const double eta = (total_ - done) / std::max(1e-6, rate);
    if (tty_) {
      const int width = 30;
      const int filled = static_cast<int>(width * done / std::max<std::size_t>(1, total_));
      std::fprintf(stderr,
                   "\r[%s%s] %zu/%zu frames  %.1f fps  ETA %3.0f s  keyframes %zu  windows %zu ",
                   std::string(filled, '#').c_str(), std::string(width - filled, '.').c_str(), done,
                   total_, rate, eta, keyframes, windows);
      if (done == total_) std::fprintf(stderr, "\n");
    } else if (done == total_ || done >= next_log_) {
      std::fprintf(stderr, "[carve offline] %zu/%zu frames, %.1f fps, ETA %.0f s, %zu windows\n",
                   done, total_, rate, eta, windows);
      next_log_ = done + std::max<std::size_t>(1, total_ / 10);
    }
  }
  double seconds() const {
    return std::chrono::duration<double>(std::chrono::steady_clock::now() - start_).count();
  }

 private:
  std::size_t total_;
  bool enabled_, tty_;
  std::size_t next_log_ = 0;
  std::chrono::steady_clock::time_point start_ = std::chrono::steady_clock::now();
};

json windowJson(const stream::WindowResult& w) {
  return json{{"window_id", w.window_id},
              {"keyframes", w.keyframe_ids.size()},
              {"shared", w.num_shared},
              {"rejected", w.rejected},
              {"reason", w.reason},
              {"alignment_method", stream::alignMethodName(w.alignment.method)},
              {"correspondences", w.alignment.correspondences},
              {"inliers", w.alignment.inliers},
              {"residual", w.alignment.residual},
              {"relative_residual", w.alignment.relative_residual},
              {"window_scale", w.alignment.S_W_L.scale},
              {"scale_mode", stream::scaleModeName(w.scale.mode)},
              {"scale", w.scale.scale},
              {"inference_ms", w.inference_ms},
              {"alignment_ms", w.alignment_ms},
              {"output_ms", w.output_ms}};
}

}  // namespace

OfflineRunner::OfflineRunner(const OfflineOptions& options) : options_(options) {}

OfflineSummary OfflineRunner::run(const std::function<bool()>& interrupted) {
  const auto dataset = dataset::openDataset(options_.dataset);
  const auto [begin, end] = parseRange(options_.frames, dataset->size());
  const fs::path out = options_.out;
  fs::create_directories(out);
  if (options_.write_depth) {
    fs::create_directories(out / "depth");
  }

  // Engine.
  stream::EngineSpec spec = options_.spec;
  spec.useWholeProcess();  // the CLI owns its process: every core, tuned allocator
  spec.kind = options_.engine;
  if (spec.kind.empty()) {
    const Frame first = dataset->frame(begin);
    const bool has_gt = !first.ground_truth.depth_m.empty() && first.ground_truth.T_W_C &&
                        first.ground_truth.camera;
    if (!has_gt) {
      throw Error(dataset->description() +
                  " has no ground truth: choose --engine network --weights W (or tiny)");
    }
    spec.kind = "groundtruth";
  }
  std::string engine_label = spec.kind;
  if (spec.kind == "tiny") {
    const fs::path dir = tinyFixtureDir();
    spec.kind = "network";
    spec.weights = (dir / "weights.safetensors").string();
    spec.config = (dir / "config.json").string();
    engine_label = "tiny (random-weight parity fixture: geometry is meaningless)";
  }
  const auto engine = stream::makeWindowEngine(spec);

  stream::PipelineConfig config;
  config.windows.window_size = options_.window;
  config.windows.overlap = options_.overlap;
  config.keyframes.min_disparity_px = options_.keyframe_disparity_px;
  config.alignment.method = stream::alignMethodFromName(options_.align);
  config.scale.mode = stream::scaleModeFromName(options_.scale_mode);
  if (stream::mapAlignmentFromName(options_.map_alignment) == stream::MapAlignment::kOdom) {
    throw Error(
        "--map-alignment odom needs a robot's odometry (CarveNodelet only); use gravity "
        "or camera");
  }
  config.scale.fixed_scale = options_.fixed_scale;
  config.output.resolution = stream::DepthResolution::kOriginal;
  stream::Pipeline pipeline(config, *engine);

  std::unique_ptr<mapping::OctomapMapper> mapper;
  if (options_.map) {
    mapping::OctomapMapper::Config map_config;
    map_config.integrator.resolution_m = options_.resolution_m;
    map_config.integrator.max_range_m = options_.max_range_m;
    mapper = std::make_unique<mapping::OctomapMapper>(map_config);
  }

  eval::Trajectory estimated, ground_truth;
  eval::PointCloud cloud, gt_cloud;
  json intrinsics = json::array(), gt_intrinsics = json::array(), windows = json::array();
  std::vector<eval::OverviewFrame> strip;
  const std::size_t strip_every = std::max<std::size_t>(1, (end - begin) / kStripFrames);
  std::size_t outputs = 0, windows_total = 0, windows_rejected = 0;
  double inference_ms = 0.0, alignment_ms = 0.0;
  bool gt_depth_written = false;

  // Trajectory, cloud and map in the map frame the nodelet would publish.
  stream::MapAnchor anchor(stream::mapAlignmentFromName(options_.map_alignment));
  auto handle = [&](const std::vector<stream::WindowResult>& results) {
    for (const auto& w : results) {
      anchor.observe(w);
      const Eigen::Isometry3d T_map_chain = anchor.T_map_chain();
      ++windows_total;
      windows_rejected += w.rejected ? 1 : 0;
      inference_ms += w.inference_ms;
      alignment_ms += w.alignment_ms + w.output_ms;
      windows.push_back(windowJson(w));
      for (const auto& f : w.frames) {
        ++outputs;
        const double stamp_s = f.stamp_ns * 1e-9;
        const Eigen::Isometry3d T_map_C = T_map_chain * f.T_W_C;
        estimated.push_back({stamp_s, T_map_C});
        const geometry::PinholeCamera& cam = f.camera_original;
        intrinsics.push_back({{"index", f.index},
                              {"name", f.name},
                              {"stamp", stamp_s},
                              {"fx", cam.fx},
                              {"fy", cam.fy},
                              {"cx", cam.cx},
                              {"cy", cam.cy},
                              {"width", cam.width},
                              {"height", cam.height},
                              {"fov_x_deg", cam.fovX() * 180.0 / M_PI},
                              {"fov_y_deg", cam.fovY() * 180.0 / M_PI},
                              {"scale_mode", stream::scaleModeName(f.scale.mode)},
                              {"metric", f.scale.metric}});
        char name[32];
        std::snprintf(name, sizeof(name), "%06lld.png", static_cast<long long>(f.index));
        if (options_.write_depth)
          cv::imwrite((out / "depth" / name).string(), depthToMillimetres(f.depth));
        appendWorldPoints(f.depth, f.camera, f.rgb, T_map_C, kCloudStride, &cloud);
        if (mapper) {
          mapping::PointCloud cloud_C =
              mapping::depthToPointCloud(f.depth, f.camera, f.rgb, kMapStride);
          mapper->insertKeyframe(f.keyframe_id, cloud_C, T_map_C);
        }
        if (f.index >= 0 && static_cast<std::size_t>(f.index) % strip_every == 0 &&
            strip.size() < kStripFrames) {
          strip.push_back({f.rgb, f.depth, f.confidence, "frame " + std::to_string(f.index)});
        }
        // Ground truth for the same frame, on the same pixel grid as the prediction.
        const Frame source = dataset->frame(static_cast<std::size_t>(f.index));
        const auto& gt = source.ground_truth;
        if (gt.T_W_C) ground_truth.push_back({stamp_s, *gt.T_W_C});
        if (gt.camera) {
          gt_intrinsics.push_back({{"index", f.index},
                                   {"name", f.name},
                                   {"fx", gt.camera->fx},
                                   {"fy", gt.camera->fy},
                                   {"width", source.rgb.cols},
                                   {"height", source.rgb.rows}});
        }
        if (!gt.depth_m.empty() && gt.T_W_C && gt.camera) {
          cv::Mat gt_depth;
          cv::resize(gt.depth_m, gt_depth, f.depth.size(), 0, 0, cv::INTER_NEAREST);
          geometry::PinholeCamera gt_cam = gt.camera->scaled(
              static_cast<double>(f.depth.cols) / source.rgb.cols,
              static_cast<double>(f.depth.rows) / source.rgb.rows, f.depth.cols, f.depth.rows);
          appendWorldPoints(gt_depth, gt_cam, cv::Mat(), *gt.T_W_C, kCloudStride, &gt_cloud);
          if (options_.write_depth) {
            fs::create_directories(out / "gt_depth");
            cv::imwrite((out / "gt_depth" / name).string(), depthToMillimetres(gt_depth));
            gt_depth_written = true;
          }
        }
      }
    }
  };

  Progress progress(end - begin, options_.progress);
  bool stopped_early = false;
  for (std::size_t i = begin; i < end; ++i) {
    if (interrupted()) {
      stopped_early = true;
      std::cerr << "\n[carve offline] interrupted: writing what is done so far\n";
      break;
    }
    handle(pipeline.push(dataset->frame(i)));
    progress.update(i + 1 - begin, pipeline.stats().keyframes, windows_total);
  }
  handle(pipeline.flush());
  const double total_s = progress.seconds();

  // Files.
  eval::writeTumTrajectory(out / "trajectory.tum", estimated);
  if (!ground_truth.empty()) eval::writeTumTrajectory(out / "groundtruth.tum", ground_truth);
  std::ofstream(out / "intrinsics.json") << intrinsics.dump(1) << "\n";
  if (!gt_intrinsics.empty())
    std::ofstream(out / "intrinsics_gt.json") << gt_intrinsics.dump(1) << "\n";
  if (!cloud.points.empty()) eval::writePly(out / "cloud.ply", cloud);
  if (!gt_cloud.points.empty()) eval::writePly(out / "gt_cloud.ply", gt_cloud);
  const fs::path map_path = options_.octomap.empty() ? out / "map.bt" : fs::path(options_.octomap);
  json map_json;
  if (mapper && outputs > 0) {
    mapper->save(map_path.string());
    const auto stats = mapper->stats();
    map_json = {{"file", map_path.string()},
                {"resolution", options_.resolution_m},
                {"known_voxels", stats.known_voxels},
                {"occupied_voxels", stats.occupied_voxels},
                {"memory_bytes", stats.memory_bytes}};
  }

  const stream::ScaleEstimate scale = pipeline.scale();
  json report = {{"dataset", dataset->description()},
                 {"engine", engine_label},
                 {"frames", end - begin},
                 {"frames_range", {begin, end}},
                 {"stopped_early", stopped_early},
                 {"keyframes", pipeline.stats().keyframes},
                 {"outputs", outputs},
                 {"windows", windows_total},
                 {"windows_rejected", windows_rejected},
                 {"window_size", options_.window},
                 {"overlap", options_.overlap},
                 {"scale_mode", stream::scaleModeName(scale.mode)},
                 {"scale", scale.scale},
                 {"scale_metric", scale.metric},
                 {"timings",
                  {{"total_s", total_s},
                   {"frames_per_s", (end - begin) / std::max(1e-9, total_s)},
                   {"inference_ms_total", inference_ms},
                   {"alignment_and_outputs_ms_total", alignment_ms}}},
                 {"per_window", windows},
                 {"map", map_json}};

  std::ostringstream text;
  text << std::fixed << std::setprecision(4);
  text << "carve offline: " << dataset->description() << "\n"
       << "  engine       : " << engine_label << "\n"
       << "  frames       : " << (end - begin) << (stopped_early ? " (interrupted)" : "")
       << ", keyframes " << pipeline.stats().keyframes << ", outputs " << outputs << "\n"
       << "  windows      : " << windows_total << " (" << windows_rejected << " rejected), "
       << options_.window << " frames / " << options_.overlap << " shared\n"
       << "  scale        : " << stream::scaleModeName(scale.mode)
       << (scale.metric ? " (metric)" : " (not metric: window-normalised units)") << "\n";

  std::vector<Eigen::Isometry3d> est_poses, gt_poses;
  std::vector<Eigen::Vector3f> overview_points = cloud.points;
  std::vector<std::string> lines;
  if (ground_truth.size() >= 3 && estimated.size() >= 3) {
    const eval::AteResult ate =
        eval::computeAte(ground_truth, estimated, eval::TrajectoryAlignment::kSim3);
    report["ate"] = {{"rmse", ate.rmse}, {"mean", ate.mean},   {"median", ate.median},
                     {"max", ate.max},   {"scale", ate.scale}, {"pairs", ate.pairs},
                     {"align", "sim3"}};
    text << "  ATE (sim3)   : " << ate.rmse << " m RMSE over " << ate.pairs << " poses\n";
    lines.push_back("ATE (Sim(3)-aligned) " + std::to_string(ate.rmse * 100).substr(0, 5) +
                    " cm over " + std::to_string(ate.pairs) + " poses");
    // The overview shows everything in the ground truth's frame.
    for (const auto& p : estimated) est_poses.push_back(ate.S_gt_est.applyToPose(p.T_W_C));
    for (auto& point : overview_points)
      point = ate.S_gt_est.apply(point.cast<double>()).cast<float>();
    for (const auto& p : ground_truth) gt_poses.push_back(p.T_W_C);
    if (!gt_cloud.points.empty() && !cloud.points.empty()) {
      // In the ground truth's frame first (the map frame is levelled, the ground truth's is not);
      // evaluateClouds then refines the alignment as before.
      eval::PointCloud cloud_gt_frame = cloud;
      cloud_gt_frame.points = overview_points;
      const eval::CloudResult c = eval::evaluateClouds(gt_cloud, cloud_gt_frame);
      report["cloud"] = {{"chamfer_l1", c.chamfer_l1},     {"accuracy", c.accuracy},
                         {"completion", c.completion},     {"fscore_5cm", c.fscore_5cm},
                         {"fscore_25cm", c.fscore_25cm},   {"fscore_50cm", c.fscore_50cm},
                         {"alignment", c.alignment_method}};
      text << "  cloud        : Chamfer-L1 " << c.chamfer_l1 << " m, F@5cm " << c.fscore_5cm
           << "\n";
    }
  } else {
    for (const auto& p : estimated) est_poses.push_back(p.T_W_C);
  }
  if (!map_json.is_null()) {
    text << "  map          : " << map_json["occupied_voxels"].get<std::size_t>() << " occupied / "
         << map_json["known_voxels"].get<std::size_t>() << " known voxels at "
         << options_.resolution_m << " -> " << map_path.string() << "\n";
  }
  std::ofstream(out / "report.json") << report.dump(2) << "\n";

  eval::OverviewInput overview;
  overview.title = "carve_ros offline - engine: " + engine_label;
  overview.lines = {dataset->description(), std::to_string(end - begin) + " frames, " +
                                                std::to_string(windows_total) + " windows, scale " +
                                                stream::scaleModeName(scale.mode) +
                                                (scale.metric ? " (metric)" : " (not metric)")};
  overview.lines.insert(overview.lines.end(), lines.begin(), lines.end());
  overview.points_W = std::move(overview_points);
  overview.estimated_T_W_C = est_poses;
  overview.ground_truth_T_W_C = gt_poses;
  overview.frames = strip;
  cv::imwrite((out / "overview.png").string(), eval::renderOverview(overview));

  text << "  outputs      : " << out.string() << "/{trajectory.tum"
       << (ground_truth.empty() ? "" : ",groundtruth.tum") << ",intrinsics.json"
       << (options_.write_depth ? ",depth/" : "") << (gt_depth_written ? ",gt_depth/" : "")
       << ",cloud.ply" << (mapper ? ",map.bt" : "") << ",report.json,overview.png}\n"
       << "  time         : " << std::setprecision(1) << total_s << " s ("
       << (end - begin) / std::max(1e-9, total_s) << " frames/s)\n";
  return OfflineSummary{text.str()};
}

}  // namespace carve::tools
