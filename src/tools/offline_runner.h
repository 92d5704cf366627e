#pragma once

#include <cstddef>
#include <filesystem>
#include <functional>
#include <memory>
#include <ostream>
#include <string>
#include <vector>

#include <nlohmann/json_fwd.hpp>

#include "carve_ros/core/dataset/dataset.h"
#include "carve_ros/core/geometry/sim3.h"
#include "carve_ros/core/stream/engine_factory.h"
#include "carve_ros/core/stream/map_alignment.h"
#include "carve_ros/core/stream/pipeline.h"
#include "carve_ros/core/stream/window_size_planner.h"

namespace carve::tools {

struct OfflineOptions {
  std::string dataset;
  std::string out;
  std::string engine;  // groundtruth | tiny | network; "" = groundtruth when the dataset has it
  stream::EngineSpec spec;  // weights, config, key_mapping, device, dtype, threads, corrupt
  int window = 16;
  bool window_auto = false;  // --window auto: from the free memory (stream/window_size_planner.h)
  int overlap = 4;
  double keyframe_disparity_px = 0.0;
  std::string align = "median_scale_points";
  std::string overlap_policy = "fuse";  // first | latest | best_confidence | fuse
  std::string scale_mode = "none";
  double fixed_scale = 1.0;
  std::string map_alignment = "gravity";  // gravity | camera (odom needs a robot: nodelet only)
  // estimated | calibrated | auto: with calibrated/auto the dataset's intrinsics
  // (ground_truth.camera) become each frame's calibration.
  std::string intrinsics = "estimated";
  std::string calibrated_depth;  // keep_depth | focal_ratio; "" = IntrinsicsConfig's default
  std::string frames;            // "A:B"
  double resolution_m = 0.05;
  double max_range_m = 4.0;
  std::string octomap;  // "" = OUT/map.bt
  bool map = true;
  bool loop_closure = true;  // revisits closed through a pose graph (needs the loop module)
  bool relevel = true;       // re-estimate the gravity-aligned map's up as the map grows
  bool write_depth = true;
  bool progress = true;
};

struct OfflineSummary {
  std::string text;  // what the tool prints at the end
};

// Runs dataset -> Pipeline -> outputs (files listed in offline_main.cpp). `interrupted` is
// polled between frames: when it returns true the run stops and writes what it has.
class OfflineRunner {
 public:
  explicit OfflineRunner(const OfflineOptions& options);
  // open() -> streamFrames() -> writeFiles() -> report().
  OfflineSummary run(const std::function<bool()>& interrupted);

 private:
  struct Session;     // the open dataset, engine, pipeline and map of one run
  struct Results;     // what the streaming loop gathers
  struct Evaluation;  // the trajectory evaluation and what the overview draws

  // Opens the dataset (and its frame range), the output folder, the engine, the pipeline and
  // the map.
  Session open() const;
  std::unique_ptr<stream::WindowEngine> openEngine(const dataset::Dataset& dataset,
                                                   std::size_t begin, std::string* label) const;
  stream::PipelineConfig pipelineConfig() const;
  // The streaming loop: every frame of the range through the pipeline, then its flush.
  Results streamFrames(Session& session, const std::function<bool()>& interrupted) const;
  // One batch of window results, anchored in the map frame the nodelet would publish.
  void collectWindows(const std::vector<stream::WindowResult>& windows, Session& session,
                      Results* results) const;
  void collectFrame(const stream::FrameOutput& frame, const Eigen::Isometry3d& T_map_C,
                    Session& session, Results* results) const;
  // Applies the final loop corrections and re-levelling to the trajectory, the cloud and the map.
  void applyCorrections(Session& session, Results* results) const;
  void collectGroundTruth(const stream::FrameOutput& frame, double stamp_s,
                          const std::string& depth_name, Session& session, Results* results) const;
  // trajectory.tum, groundtruth.tum, intrinsics(_gt).json, clouds, map; returns the map's
  // report entry (null without a map).
  nlohmann::json writeFiles(Session& session, const Results& results) const;
  std::filesystem::path mapPath(const Session& session) const;
  // Evaluation (depth, ATE, cloud), report.json, overview.png and the printed summary.
  OfflineSummary report(const Session& session, const Results& results,
                        const nlohmann::json& map_json) const;
  void evaluateDepth(const Results& results, nlohmann::json* report, std::ostream& text) const;
  // The map frame's up against the ground truth's (report "map_up"), over the re-levellings.
  void evaluateMapUp(const Results& results, const geometry::Sim3& S_gt_est, nlohmann::json* report,
                     std::ostream& text) const;
  Evaluation evaluateTrajectoryAndCloud(const Results& results, nlohmann::json* report,
                                        std::ostream& text) const;
  void writeOverview(const Session& session, const Results& results, Evaluation evaluation,
                     const stream::ScaleEstimate& scale) const;

  OfflineOptions options_;
};

}  // namespace carve::tools
