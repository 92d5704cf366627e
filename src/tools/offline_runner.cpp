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
#include <tuple>
#include <utility>

#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "carve_ros/core/common/error.h"
#include "carve_ros/core/common/point_cloud.h"
#include "carve_ros/core/common/trajectory.h"
#include "carve_ros/core/dataset/dataset.h"
#include "carve_ros/core/eval/cloud_metrics.h"
#include "carve_ros/core/eval/map_up.h"
#include "carve_ros/core/eval/overview_image.h"
#include "carve_ros/core/eval/ply.h"
#include "carve_ros/core/eval/trajectory_metrics.h"
#include "carve_ros/core/eval/tum_trajectory.h"
#include "carve_ros/core/eval/video_depth_metrics.h"
#include "carve_ros/core/geometry/unprojection.h"
#include "carve_ros/core/loop/map_builder.h"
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
constexpr int kDepthEvalStride = 4;  // pixels between depth-metric samples (bounded memory)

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
                       PointCloud* cloud) {
  const geometry::PixelRays rays(camera, depth.cols, depth.rows);
  geometry::forEachValidPixel(depth, stride, [&](int u, int v, float z) {
    cloud->points.push_back((T_W_C * rays.point(u, v, z)).cast<float>());
    if (!rgb.empty()) {
      const cv::Vec3b c = rgb.at<cv::Vec3b>(v * rgb.rows / depth.rows, u * rgb.cols / depth.cols);
      cloud->colors.push_back({c[0], c[1], c[2]});
    }
  });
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

// A stamp exactly as trajectory.tum writes it (seconds, 6 decimals).
double tumStamp(std::int64_t stamp_ns) { return std::stod(eval::formatTumStamp(stamp_ns * 1e-9)); }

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

// One run's open inputs: the dataset and its frame range, the engine, the pipeline, the map.
struct OfflineRunner::Session {
  std::unique_ptr<dataset::Dataset> dataset;
  std::size_t begin = 0, end = 0;
  fs::path out;
  std::string engine_label;
  std::unique_ptr<stream::WindowEngine> engine;
  stream::PipelineConfig config;
  bool use_calibration = false;  // the dataset's intrinsics become each frame's calibration
  std::unique_ptr<stream::Pipeline> pipeline;
  std::unique_ptr<mapping::OctomapMapper> mapper;
  // The map frame, loop closure (--loop-closure) and re-levelling (--relevel), as the nodelet.
  std::unique_ptr<loop::MapBuilder> map;
};

// What the streaming loop gathers from the windows, in the map frame the nodelet would publish.
struct OfflineRunner::Results {
  Trajectory estimated, ground_truth;
  PointCloud cloud, gt_cloud;
  json intrinsics = json::array(), gt_intrinsics = json::array(), windows = json::array();
  std::vector<eval::OverviewFrame> strip;
  std::size_t strip_every = 1;
  std::size_t outputs = 0, windows_total = 0, windows_rejected = 0;
  double inference_ms = 0.0, alignment_ms = 0.0;
  bool gt_depth_written = false;
  std::vector<cv::Mat> eval_gt_depth, eval_depth;  // subsampled, for the depth metrics
  std::vector<Eigen::Isometry3d> eval_gt_pose;     // of each eval_gt_depth
  geometry::PinholeCamera eval_gt_camera;          // of the subsampled grid
  std::size_t calibrated_outputs = 0;
  double focal_error_sum = 0.0, focal_error_max = 0.0;
  bool stopped_early = false;
  double total_s = 0.0;
  // Per estimated pose: its keyframe, the re-levelling in force when it was published and the
  // cloud points it added ([begin, end) of cloud.points): what a correction re-poses.
  std::vector<std::int64_t> keyframe_ids;
  std::vector<Eigen::Matrix3d> R_level;
  Eigen::Matrix3d R_level_now = Eigen::Matrix3d::Identity();
  json levels = json::array();
  std::vector<std::pair<std::size_t, std::size_t>> cloud_ranges;
  json loops = json::array(), loops_rejected = json::array();
  std::vector<std::pair<std::int64_t, std::int64_t>> loop_keyframes;  // accepted (a, b)
};

// The trajectory evaluation and what the overview draws (in the ground truth's frame when
// there is one).
struct OfflineRunner::Evaluation {
  std::vector<Eigen::Isometry3d> est_poses, gt_poses;
  std::vector<Eigen::Vector3f> overview_points;
  std::vector<std::string> lines;
};

OfflineRunner::OfflineRunner(const OfflineOptions& options) : options_(options) {}

OfflineSummary OfflineRunner::run(const std::function<bool()>& interrupted) {
  Session session = open();
  Results results = streamFrames(session, interrupted);
  const json map_json = writeFiles(session, results);
  return report(session, results, map_json);
}

OfflineRunner::Session OfflineRunner::open() const {
  Session s;
  s.dataset = dataset::openDataset(options_.dataset);
  std::tie(s.begin, s.end) = parseRange(options_.frames, s.dataset->size());
  s.out = options_.out;
  fs::create_directories(s.out);
  if (options_.write_depth) {
    fs::create_directories(s.out / "depth");
  }
  s.engine = openEngine(*s.dataset, s.begin, &s.engine_label);
  s.config = pipelineConfig();
  s.use_calibration = s.config.intrinsics.mode != stream::IntrinsicsMode::kEstimated;
  s.pipeline = std::make_unique<stream::Pipeline>(s.config, *s.engine);
  if (options_.map) {
    mapping::OctomapMapper::Config map_config;
    map_config.integrator.resolution_m = options_.resolution_m;
    map_config.integrator.max_range_m = options_.max_range_m;
    s.mapper = std::make_unique<mapping::OctomapMapper>(map_config);
  }
  loop::MapBuilderConfig map_config;
  map_config.alignment = stream::mapAlignmentFromName(options_.map_alignment);
  map_config.loop_closure = options_.loop_closure;
  map_config.relevel = options_.relevel;
  map_config.use_calibration = s.use_calibration;
  map_config.max_keyframes = std::max<std::size_t>(1, s.end - s.begin);  // every output
  s.map = std::make_unique<loop::MapBuilder>(map_config, *s.engine);
  return s;
}

std::unique_ptr<stream::WindowEngine> OfflineRunner::openEngine(const dataset::Dataset& dataset,
                                                                std::size_t begin,
                                                                std::string* label) const {
  stream::EngineSpec spec = options_.spec;
  spec.useWholeProcess();  // the CLI owns its process: every core, tuned allocator
  spec.kind = options_.engine;
  if (spec.kind.empty()) {
    const Frame first = dataset.frame(begin);
    const bool has_gt = !first.ground_truth.depth_m.empty() && first.ground_truth.T_W_C &&
                        first.ground_truth.camera;
    if (!has_gt) {
      throw Error(dataset.description() +
                  " has no ground truth: choose --engine network --weights W (or tiny)");
    }
    spec.kind = "groundtruth";
  }
  *label = spec.kind;
  if (spec.kind == "tiny") {
    const fs::path dir = tinyFixtureDir();
    spec.kind = "network";
    spec.weights = (dir / "weights.safetensors").string();
    spec.config = (dir / "config.json").string();
    *label = "tiny (random-weight parity fixture: geometry is meaningless)";
  }
  return stream::makeWindowEngine(spec);
}

stream::PipelineConfig OfflineRunner::pipelineConfig() const {
  stream::PipelineConfig config;
  config.windows.window_size = options_.window;
  config.windows.overlap = options_.overlap;
  const std::string engine_kind = options_.engine.empty() ? "groundtruth" : options_.engine;
  if (options_.window_auto && engine_kind == "groundtruth") {
    std::cerr << "--window auto = " << options_.window
              << ": the groundtruth engine runs no network (the default is kept)\n";
  } else if (options_.window_auto) {
    // open() loaded the engine already: its weights are in use, the outputs are the images'.
    stream::EngineSpec spec = options_.spec;
    if (engine_kind == "tiny") spec.config = (tinyFixtureDir() / "config.json").string();
    stream::EngineMemorySpec memory = stream::engineMemorySpec(spec, /*original_output=*/true);
    memory.weights_loaded = true;
    stream::WindowSizePlannerConfig planner;
    planner.overlap = options_.overlap;
    const stream::WindowSizePlan plan = stream::planWindowSizeForDevice(memory, planner);
    config.windows.window_size = plan.window_size;
    std::cerr << plan.reason << "\n";
  }
  config.keyframes.min_disparity_px = options_.keyframe_disparity_px;
  config.alignment.method = stream::alignMethodFromName(options_.align);
  config.overlap_policy = stream::overlapPolicyFromName(options_.overlap_policy);
  config.scale.mode = stream::scaleModeFromName(options_.scale_mode);
  if (stream::mapAlignmentFromName(options_.map_alignment) == stream::MapAlignment::kOdom) {
    throw Error(
        "--map-alignment odom needs a robot's odometry (CarveNodelet only); use gravity "
        "or camera");
  }
  config.scale.fixed_scale = options_.fixed_scale;
  config.output.resolution = stream::DepthResolution::kOriginal;
  config.intrinsics.mode = stream::intrinsicsModeFromName(options_.intrinsics);
  if (!options_.calibrated_depth.empty())
    config.intrinsics.depth = stream::calibratedDepthFromName(options_.calibrated_depth);
  return config;
}

OfflineRunner::Results OfflineRunner::streamFrames(Session& s,
                                                   const std::function<bool()>& interrupted) const {
  Results r;
  r.strip_every = std::max<std::size_t>(1, (s.end - s.begin) / kStripFrames);
  Progress progress(s.end - s.begin, options_.progress);
  for (std::size_t i = s.begin; i < s.end; ++i) {
    if (interrupted()) {
      r.stopped_early = true;
      std::cerr << "\n[carve offline] interrupted: writing what is done so far\n";
      break;
    }
    Frame frame = s.dataset->frame(i);
    if (s.use_calibration) frame.calibration = frame.ground_truth.camera;
    collectWindows(s.pipeline->push(std::move(frame)), s, &r);
    progress.update(i + 1 - s.begin, s.pipeline->stats().keyframes, r.windows_total);
  }
  collectWindows(s.pipeline->flush(), s, &r);
  applyCorrections(s, &r);
  r.total_s = progress.seconds();
  return r;
}

void OfflineRunner::collectWindows(const std::vector<stream::WindowResult>& windows, Session& s,
                                   Results* r) const {
  for (const auto& w : windows) {
    s.map->anchor(w);
    ++r->windows_total;
    r->windows_rejected += w.rejected ? 1 : 0;
    r->inference_ms += w.inference_ms;
    r->alignment_ms += w.alignment_ms + w.output_ms;
    r->windows.push_back(windowJson(w));
    for (const auto& f : w.frames) {
      r->keyframe_ids.push_back(f.keyframe_id);
      r->R_level.push_back(s.map->levelRotation());
      collectFrame(f, s.map->mapPose(f), s, r);
    }
    const loop::MapBuilder::Update update = s.map->addWindow(w);
    for (const loop::LoopEvent& e : update.loops) {
      json entry = {{"keyframe_a", e.keyframe_a},
                    {"keyframe_b", e.keyframe_b},
                    {"stamp_a", tumStamp(e.stamp_a)},
                    {"stamp_b", tumStamp(e.stamp_b)},
                    {"similarity", e.similarity},
                    {"inliers", e.inliers},
                    {"drift_m", e.drift_m},
                    {"drift_deg", e.drift_deg},
                    {"measure_ms", e.measure_ms},
                    {"found_by", e.by_proximity ? "proximity" : "images"},
                    {"depth_agreement", e.depth_agreement}};
      if (e.accepted) {
        entry["correction_m"] = e.correction_m;
        entry["correction_deg"] = e.correction_deg;
        entry["optimise_ms"] = e.optimise_ms;
        entry["graph_nodes"] = e.graph_nodes;
        entry["graph_edges"] = e.graph_edges;
        r->loops.push_back(entry);
        r->loop_keyframes.emplace_back(e.keyframe_a, e.keyframe_b);
      } else {
        entry["reason"] = e.reason;
        r->loops_rejected.push_back(entry);
      }
    }
    for (const loop::MapCorrectionEvent& c : update.corrections) {
      if (c.kind != loop::MapCorrectionEvent::Kind::kLevel) continue;
      r->levels.push_back({{"keyframe", w.frames.back().keyframe_id},
                           {"stamp", tumStamp(w.frames.back().stamp_ns)},
                           {"angle_deg", c.level_deg},
                           {"supporting_keyframes", c.supporting_keyframes},
                           {"keyframes", c.level_keyframes}});
    }
  }
}

void OfflineRunner::applyCorrections(Session& s, Results* r) const {
  // Every output at its final map pose; its cloud points move with it.
  std::map<mapping::KeyframeId, Eigen::Isometry3d> map_poses;
  for (const loop::MapKeyframe& k : s.map->keyframes()) map_poses[k.keyframe_id] = k.T_map_C;
  r->R_level_now = s.map->levelRotation();
  for (std::size_t i = 0; i < r->keyframe_ids.size(); ++i) {
    const auto it = map_poses.find(r->keyframe_ids[i]);
    if (it == map_poses.end()) continue;
    const Eigen::Isometry3d move = it->second * r->estimated[i].T_W_C.inverse();
    for (std::size_t p = r->cloud_ranges[i].first; p < r->cloud_ranges[i].second; ++p)
      r->cloud.points[p] = (move * r->cloud.points[p].cast<double>()).cast<float>();
    r->estimated[i].T_W_C = it->second;
  }
  if (s.mapper && (!r->loops.empty() || !r->levels.empty())) {
    s.mapper->updatePoses(map_poses);
    s.mapper->waitForRebuild();
  }
}

void OfflineRunner::collectFrame(const stream::FrameOutput& f, const Eigen::Isometry3d& T_map_C,
                                 Session& s, Results* r) const {
  ++r->outputs;
  if (f.calibrated) {
    ++r->calibrated_outputs;
    r->focal_error_sum += std::abs(f.focal_error);
    r->focal_error_max = std::max(r->focal_error_max, std::abs(f.focal_error));
  }
  const double stamp_s = f.stamp_ns * 1e-9;
  r->estimated.push_back({stamp_s, T_map_C});
  const geometry::PinholeCamera& cam = f.camera_original;
  r->intrinsics.push_back({{"index", f.index},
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
                           {"calibrated", f.calibrated},
                           {"focal_error", f.focal_error},
                           {"scale_mode", stream::scaleModeName(f.scale.mode)},
                           {"metric", f.scale.metric}});
  char name[32];
  std::snprintf(name, sizeof(name), "%06lld.png", static_cast<long long>(f.index));
  if (options_.write_depth)
    cv::imwrite((s.out / "depth" / name).string(), depthToMillimetres(f.depth));
  const std::size_t cloud_begin = r->cloud.points.size();
  appendWorldPoints(f.depth, f.camera, f.rgb, T_map_C, kCloudStride, &r->cloud);
  r->cloud_ranges.emplace_back(cloud_begin, r->cloud.points.size());
  if (s.mapper) {
    PointCloud cloud_C = mapping::depthToPointCloud(f.depth, f.camera, f.rgb, kMapStride);
    s.mapper->insertKeyframe(f.keyframe_id, cloud_C, T_map_C);
  }
  if (f.index >= 0 && static_cast<std::size_t>(f.index) % r->strip_every == 0 &&
      r->strip.size() < kStripFrames) {
    r->strip.push_back({f.rgb, f.depth, f.confidence, "frame " + std::to_string(f.index)});
  }
  collectGroundTruth(f, stamp_s, name, s, r);
}

void OfflineRunner::collectGroundTruth(const stream::FrameOutput& f, double stamp_s,
                                       const std::string& depth_name, Session& s,
                                       Results* r) const {
  // Ground truth for the same frame, on the same pixel grid as the prediction.
  const Frame source = s.dataset->frame(static_cast<std::size_t>(f.index));
  const auto& gt = source.ground_truth;
  if (gt.T_W_C) r->ground_truth.push_back({stamp_s, *gt.T_W_C});
  if (gt.camera) {
    r->gt_intrinsics.push_back({{"index", f.index},
                                {"name", f.name},
                                {"fx", gt.camera->fx},
                                {"fy", gt.camera->fy},
                                {"width", source.rgb.cols},
                                {"height", source.rgb.rows}});
  }
  if (gt.depth_m.empty() || !gt.T_W_C || !gt.camera) return;
  cv::Mat gt_depth;
  cv::resize(gt.depth_m, gt_depth, f.depth.size(), 0, 0, cv::INTER_NEAREST);
  geometry::PinholeCamera gt_cam = gt.camera->scaled(
      static_cast<double>(f.depth.cols) / source.rgb.cols,
      static_cast<double>(f.depth.rows) / source.rgb.rows, f.depth.cols, f.depth.rows);
  appendWorldPoints(gt_depth, gt_cam, cv::Mat(), *gt.T_W_C, kCloudStride, &r->gt_cloud);
  r->eval_gt_depth.push_back(eval::subsampleDepth(gt_depth, kDepthEvalStride));
  r->eval_gt_pose.push_back(*gt.T_W_C);
  r->eval_gt_camera = gt_cam.scaled(1.0 / kDepthEvalStride, 1.0 / kDepthEvalStride,
                                    r->eval_gt_depth.back().cols, r->eval_gt_depth.back().rows);
  r->eval_depth.push_back(eval::subsampleDepth(f.depth, kDepthEvalStride));
  if (options_.write_depth) {
    fs::create_directories(s.out / "gt_depth");
    cv::imwrite((s.out / "gt_depth" / depth_name).string(), depthToMillimetres(gt_depth));
    r->gt_depth_written = true;
  }
}

json OfflineRunner::writeFiles(Session& s, const Results& r) const {
  eval::writeTumTrajectory(s.out / "trajectory.tum", r.estimated);
  if (!r.ground_truth.empty()) eval::writeTumTrajectory(s.out / "groundtruth.tum", r.ground_truth);
  std::ofstream(s.out / "intrinsics.json") << r.intrinsics.dump(1) << "\n";
  if (!r.gt_intrinsics.empty())
    std::ofstream(s.out / "intrinsics_gt.json") << r.gt_intrinsics.dump(1) << "\n";
  if (!r.cloud.points.empty()) eval::writePly(s.out / "cloud.ply", r.cloud);
  if (!r.gt_cloud.points.empty()) eval::writePly(s.out / "gt_cloud.ply", r.gt_cloud);
  json map_json;
  if (s.mapper && r.outputs > 0) {
    const fs::path map_path = mapPath(s);
    s.mapper->save(map_path.string());
    const auto stats = s.mapper->stats();
    map_json = {{"file", map_path.string()},
                {"resolution", options_.resolution_m},
                {"known_voxels", stats.known_voxels},
                {"occupied_voxels", stats.occupied_voxels},
                {"memory_bytes", stats.memory_bytes}};
  }
  return map_json;
}

fs::path OfflineRunner::mapPath(const Session& s) const {
  return options_.octomap.empty() ? s.out / "map.bt" : fs::path(options_.octomap);
}

OfflineSummary OfflineRunner::report(const Session& s, const Results& r,
                                     const json& map_json) const {
  const stream::ScaleEstimate scale = s.pipeline->scale();
  const std::size_t frames = s.end - s.begin;
  const double focal_error_mean =
      r.calibrated_outputs > 0 ? r.focal_error_sum / r.calibrated_outputs : 0.0;
  json report = {{"dataset", s.dataset->description()},
                 {"engine", s.engine_label},
                 {"frames", frames},
                 {"frames_range", {s.begin, s.end}},
                 {"stopped_early", r.stopped_early},
                 {"keyframes", s.pipeline->stats().keyframes},
                 {"outputs", r.outputs},
                 {"windows", r.windows_total},
                 {"windows_rejected", r.windows_rejected},
                 {"window_size", options_.window},
                 {"overlap", options_.overlap},
                 {"overlap_policy", options_.overlap_policy},
                 {"scale_mode", stream::scaleModeName(scale.mode)},
                 {"scale", scale.scale},
                 {"scale_metric", scale.metric},
                 {"timings",
                  {{"total_s", r.total_s},
                   {"frames_per_s", frames / std::max(1e-9, r.total_s)},
                   {"inference_ms_total", r.inference_ms},
                   {"alignment_and_outputs_ms_total", r.alignment_ms}}},
                 {"intrinsics",
                  {{"mode", stream::intrinsicsModeName(s.config.intrinsics.mode)},
                   {"calibrated_depth", stream::calibratedDepthName(s.config.intrinsics.depth)},
                   {"calibrated_outputs", r.calibrated_outputs},
                   {"focal_error_mean_abs", focal_error_mean},
                   {"focal_error_max_abs", r.focal_error_max}}},
                 {"per_window", r.windows},
                 {"loop_closure", options_.loop_closure},
                 {"loops", r.loops},
                 {"loops_rejected", r.loops_rejected},
                 {"map", map_json}};

  std::ostringstream text;
  text << std::fixed << std::setprecision(4);
  text << "carve offline: " << s.dataset->description() << "\n"
       << "  engine       : " << s.engine_label << "\n"
       << "  frames       : " << frames << (r.stopped_early ? " (interrupted)" : "")
       << ", keyframes " << s.pipeline->stats().keyframes << ", outputs " << r.outputs << "\n"
       << "  windows      : " << r.windows_total << " (" << r.windows_rejected << " rejected), "
       << options_.window << " frames / " << options_.overlap << " shared\n"
       << "  scale        : " << stream::scaleModeName(scale.mode)
       << (scale.metric ? " (metric)" : " (not metric: window-normalised units)") << "\n"
       << "  intrinsics   : " << stream::intrinsicsModeName(s.config.intrinsics.mode);
  if (s.use_calibration) {
    text << " (" << stream::calibratedDepthName(s.config.intrinsics.depth) << "), "
         << r.calibrated_outputs << " calibrated outputs, |focal error| mean " << focal_error_mean
         << " max " << r.focal_error_max;
  }
  text << "\n";
  if (const loop::LoopCloser* loop = s.map->loopCloser()) {
    const loop::LoopClosureStats& st = loop->stats();
    text << "  loops        : " << r.loops.size() << " accepted, " << r.loops_rejected.size()
         << " rejected (" << st.revisits << " keyframes with a revisit candidate, "
         << st.proximity_revisits << " of them by proximity; " << st.proximity_checks
         << " covisibility tests)\n";
  } else {
    text << "  loops        : loop closure off\n";
  }
  evaluateDepth(r, &report, text);
  Evaluation evaluation = evaluateTrajectoryAndCloud(r, &report, text);
  if (!map_json.is_null()) {
    text << "  map          : " << map_json["occupied_voxels"].get<std::size_t>() << " occupied / "
         << map_json["known_voxels"].get<std::size_t>() << " known voxels at "
         << options_.resolution_m << " -> " << mapPath(s).string() << "\n";
  }
  std::ofstream(s.out / "report.json") << report.dump(2) << "\n";
  writeOverview(s, r, std::move(evaluation), scale);

  text << "  outputs      : " << s.out.string() << "/{trajectory.tum"
       << (r.ground_truth.empty() ? "" : ",groundtruth.tum") << ",intrinsics.json"
       << (options_.write_depth ? ",depth/" : "") << (r.gt_depth_written ? ",gt_depth/" : "")
       << ",cloud.ply" << (s.mapper ? ",map.bt" : "") << ",report.json,overview.png}\n"
       << "  time         : " << std::setprecision(1) << r.total_s << " s ("
       << frames / std::max(1e-9, r.total_s) << " frames/s)\n";
  return OfflineSummary{text.str()};
}

void OfflineRunner::evaluateDepth(const Results& r, json* report, std::ostream& text) const {
  if (r.eval_gt_depth.empty()) return;
  // Video depth (one scale for the sequence) shows window-to-window scale errors; per-frame
  // scaling shows the depth maps' shape alone.
  json depth_json;
  for (const auto alignment : {eval::DepthAlignment::kSequence, eval::DepthAlignment::kFrame}) {
    try {
      const eval::DepthResult d = eval::evaluateDepth(r.eval_gt_depth, r.eval_depth, alignment);
      depth_json[eval::toString(alignment)] = {{"abs_rel", d.abs_rel},
                                               {"delta1", d.delta1},
                                               {"frames", d.frames},
                                               {"pixels", d.pixels},
                                               {"scale", d.scale}};
      text << "  depth (" << eval::toString(alignment) << ")"
           << std::string(alignment == eval::DepthAlignment::kFrame ? 3 : 0, ' ') << ": abs-rel "
           << d.abs_rel << ", delta1 " << d.delta1 << "\n";
    } catch (const Error& e) {
      depth_json[eval::toString(alignment)] = {{"error", e.what()}};
    }
  }
  depth_json["pixel_stride"] = kDepthEvalStride;
  (*report)["depth"] = depth_json;
}

void OfflineRunner::evaluateMapUp(const Results& r, const geometry::Sim3& S_gt_est, json* report,
                                  std::ostream& text) const {
  if (r.eval_gt_depth.size() < 10 || r.R_level.size() != r.estimated.size()) return;
  // The true up: the dominant horizontal surfaces of the ground-truth depth over the whole
  // sequence; the map's orientation from the cameras' (a rotation average, see eval/map_up.h).
  const Eigen::Vector3d up_gt = eval::trueUp(r.eval_gt_depth, r.eval_gt_camera, r.eval_gt_pose);
  Eigen::Matrix3d R_gt_map = S_gt_est.R;
  if (r.ground_truth.size() == r.estimated.size()) {
    std::vector<Eigen::Isometry3d> gt, est;
    for (std::size_t i = 0; i < r.estimated.size(); ++i) {
      gt.push_back(r.ground_truth[i].T_W_C);
      est.push_back(r.estimated[i].T_W_C);
    }
    R_gt_map = eval::mapOrientation(gt, est);
  }
  const Eigen::Vector3d up_map = (R_gt_map.transpose() * up_gt).normalized();
  // The angle of a map frame's z axis (expressed in the final map frame) to the true up.
  auto upErrorDeg = [&](const Eigen::Vector3d& z) {
    return std::acos(std::clamp(z.dot(up_map), -1.0, 1.0)) * 180.0 / M_PI;
  };
  // The map frame in force when keyframe i was published.
  auto errorDeg = [&](std::size_t i) {
    return upErrorDeg(r.R_level_now * r.R_level[i].transpose() * Eigen::Vector3d::UnitZ());
  };
  double max_from_100 = 0.0;
  for (std::size_t i = 100; i < r.R_level.size(); ++i)
    max_from_100 = std::max(max_from_100, errorDeg(i));
  const double first = errorDeg(0), last = errorDeg(r.R_level.size() - 1);
  // The map as it stands at the end: after a re-level that came with the last window.
  const double end = upErrorDeg(Eigen::Vector3d::UnitZ());
  (*report)["map_up"] = {{"relevels", r.levels},
                         {"error_deg_first", first},
                         {"error_deg_final", last},
                         {"error_deg_end", end},
                         {"error_deg_max_from_keyframe_100", max_from_100},
                         {"true_up_in_ground_truth", {up_gt.x(), up_gt.y(), up_gt.z()}},
                         {"truth", "dominant horizontal surfaces of the ground-truth depth"}};
  text << "  map up       : " << first << " deg off the true up at first, " << last
       << " when the last keyframe was published, " << end << " at the end, " << r.levels.size()
       << " re-level(s)";
  if (r.R_level.size() > 100) text << ", max " << max_from_100 << " from keyframe 100 on";
  text << "\n";
}

OfflineRunner::Evaluation OfflineRunner::evaluateTrajectoryAndCloud(const Results& r, json* report,
                                                                    std::ostream& text) const {
  Evaluation e;
  e.overview_points = r.cloud.points;
  if (r.ground_truth.size() < 3 || r.estimated.size() < 3) {
    for (const auto& p : r.estimated) e.est_poses.push_back(p.T_W_C);
    return e;
  }
  const eval::AteResult ate =
      eval::computeAte(r.ground_truth, r.estimated, eval::TrajectoryAlignment::kSim3);
  (*report)["ate"] = {{"rmse", ate.rmse}, {"mean", ate.mean},   {"median", ate.median},
                      {"max", ate.max},   {"scale", ate.scale}, {"pairs", ate.pairs},
                      {"align", "sim3"}};
  text << "  ATE (sim3)   : " << ate.rmse << " m RMSE over " << ate.pairs << " poses\n";
  e.lines.push_back("ATE (Sim(3)-aligned) " + std::to_string(ate.rmse * 100).substr(0, 5) +
                    " cm over " + std::to_string(ate.pairs) + " poses");
  // The overview shows everything in the ground truth's frame.
  for (const auto& p : r.estimated) e.est_poses.push_back(ate.S_gt_est.applyToPose(p.T_W_C));
  for (auto& point : e.overview_points)
    point = ate.S_gt_est.apply(point.cast<double>()).cast<float>();
  for (const auto& p : r.ground_truth) e.gt_poses.push_back(p.T_W_C);
  evaluateMapUp(r, ate.S_gt_est, report, text);
  if (!r.gt_cloud.points.empty() && !r.cloud.points.empty()) {
    // In the ground truth's frame first (the map frame is levelled, the ground truth's is not);
    // evaluateClouds then refines the alignment as before.
    PointCloud cloud_gt_frame = r.cloud;
    cloud_gt_frame.points = e.overview_points;
    const eval::CloudResult c = eval::evaluateClouds(r.gt_cloud, cloud_gt_frame);
    (*report)["cloud"] = {{"chamfer_l1", c.chamfer_l1},     {"accuracy", c.accuracy},
                          {"completion", c.completion},     {"fscore_5cm", c.fscore_5cm},
                          {"fscore_25cm", c.fscore_25cm},   {"fscore_50cm", c.fscore_50cm},
                          {"alignment", c.alignment_method}};
    text << "  cloud        : Chamfer-L1 " << c.chamfer_l1 << " m, F@5cm " << c.fscore_5cm << "\n";
  }
  return e;
}

void OfflineRunner::writeOverview(const Session& s, const Results& r, Evaluation evaluation,
                                  const stream::ScaleEstimate& scale) const {
  eval::OverviewInput overview;
  overview.title = "carve_ros offline - engine: " + s.engine_label;
  overview.lines = {s.dataset->description(), std::to_string(s.end - s.begin) + " frames, " +
                                                  std::to_string(r.windows_total) +
                                                  " windows, scale " +
                                                  stream::scaleModeName(scale.mode) +
                                                  (scale.metric ? " (metric)" : " (not metric)")};
  overview.lines.insert(overview.lines.end(), evaluation.lines.begin(), evaluation.lines.end());
  overview.points_W = std::move(evaluation.overview_points);
  overview.estimated_T_W_C = std::move(evaluation.est_poses);
  overview.ground_truth_T_W_C = std::move(evaluation.gt_poses);
  overview.frames = r.strip;
  std::map<std::int64_t, std::size_t> index_of;
  for (std::size_t i = 0; i < r.keyframe_ids.size(); ++i) index_of[r.keyframe_ids[i]] = i;
  for (const auto& [a, b] : r.loop_keyframes) {
    if (index_of.count(a) && index_of.count(b))
      overview.loop_edges.emplace_back(index_of[a], index_of[b]);
  }
  if (!r.loops.empty())
    overview.lines.push_back(std::to_string(r.loops.size()) + " loop closures (magenta)");
  cv::imwrite((s.out / "overview.png").string(), eval::renderOverview(overview));
}

}  // namespace carve::tools
