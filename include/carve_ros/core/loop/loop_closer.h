#pragma once

#include <cstdint>
#include <limits>
#include <map>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include <Eigen/Geometry>

#include "carve_ros/core/geometry/pinhole_camera.h"
#include "carve_ros/core/loop/depth_agreement.h"
#include "carve_ros/core/loop/keyframe_store.h"
#include "carve_ros/core/loop/pose_graph.h"
#include "carve_ros/core/loop/revisit_detector.h"
#include "carve_ros/core/stream/pipeline.h"
#include "carve_ros/core/stream/window_aligner.h"
#include "carve_ros/core/stream/window_engine.h"

namespace carve::loop {

struct LoopClosureConfig {
  // Looser than the detector alone (min_relative_inliers 0.3, min_similarity 0.2, max_checks
  // 8): every candidate is measured by the engine and checked against the chain before it
  // enters the graph, so recall can be bought here (on the 500-frame loop data: 13 loops, all
  // true, against 1 at the detector's defaults).
  RevisitConfig revisit = defaultRevisit();
  PoseGraphConfig graph;
  KeyframeStoreConfig store;
  // The loop window's alignment to each side (on the half-resolution anchors: a pixel stride
  // of 2 there samples what the chain's stride 4 does at full resolution).
  stream::WindowAlignerConfig alignment = defaultAlignment();
  // Keyframes taken from each side into the loop window: the matched keyframe and its
  // neighbours (the older side centred on it, the current side ending at it).
  int side_keyframes = 4;
  // After a loop window (accepted or not), the next one waits this many keyframes: a revisit
  // lasts seconds and every keyframe of it matches.
  int keyframes_between_loops = 4;
  // Plausibility of a measured loop against the chain before any correction: the drift it
  // implies, relative to the path the chain travelled between the two keyframes (plus a floor
  // relative to the scene depth for short loops), and in rotation.
  double max_drift_per_path = 0.2;
  double min_drift_floor_depth = 0.1;  // floor = this * median anchor depth
  double max_drift_deg = 15.0;
  // A revisit is the same place, not the same scene from elsewhere: the measured distance
  // between the two cameras must be at most this fraction of the revisited view's median depth
  // (views of a room 2 m deep from 1 m apart overlap well and measure well, but joining them is
  // not closing a loop and a wrong scale there bends the map).
  double max_baseline_depth = 0.15;
  // The two sides' own consistency: the loop window's relative poses of the newer side against
  // the chain's (a window that cannot reproduce its own side is not measuring the loop).
  double max_side_rotation_deg = 3.0;
  // After the solve: a loop edge that keeps more than this many sigmas (whitened residual) is
  // taken to be wrong, removed, and the graph solved again without it.
  double max_loop_residual_sigmas = 3.0;
  // Weight of a loop edge relative to an odometry edge.
  double loop_weight = 1.0;

  // Revisits the images cannot verify (the same table from its other end: the descriptor ranks
  // such views below unrelated ones and ORB finds no inliers between them): stored keyframes
  // near the current one in the corrected trajectory -- within max_baseline_depth of its scene
  // depth and revisit.max_view_angle_deg of its viewing direction, outside the detector's
  // recent past -- are measured by the engine too when the images found nothing, the oldest
  // first (the longest loop takes back the most drift). A measured loop of either source must
  // keep its viewing directions within revisit.max_view_angle_deg as well.
  bool proximity_candidates = true;
  // ... and must see what the current keyframe sees before a loop window is spent on them: this
  // fraction of its depth covisible under the corrected trajectory's relative pose.
  double min_covisible = 0.5;
  // At most this many near keyframes (the oldest first) get that test per keyframe: each test
  // reprojects a depth map, and a camera that stays in one room has hundreds of stored
  // keyframes near it.
  int max_proximity_checks = 16;
  // Every measured loop (either source) must put the current keyframe's depth on the revisited
  // one's: this fraction of the covisible depth within depth_agreement.tolerance.
  double min_depth_agreement = 0.6;
  DepthAgreementConfig depth_agreement;

  std::string validate() const;  // empty = ok, else names the offending field(s)
  static RevisitConfig defaultRevisit();
  static stream::WindowAlignerConfig defaultAlignment();
};

// One loop window's outcome.
struct LoopEvent {
  bool accepted = false;
  std::string reason;  // why rejected; empty when accepted
  int segment = 0;
  std::int64_t keyframe_a = 0, keyframe_b = 0;  // older (the revisited place), newer (current)
  std::int64_t stamp_a = 0, stamp_b = 0;
  double similarity = 0.0;    // revisit detector: global descriptor correlation
  int inliers = 0;            // ... and RANSAC inliers
  bool by_proximity = false;  // found near in the trajectory, not by the images
  // The measured loop's DepthAgreement::agreeingFraction (-1: not measured).
  double depth_agreement = -1.0;
  stream::AlignmentReport side_a, side_b;
  // The loop's disagreement with the chain before the correction (map units / degrees).
  double drift_m = 0.0, drift_deg = 0.0;
  // The largest change of any keyframe pose the solve made.
  double correction_m = 0.0, correction_deg = 0.0;
  double measure_ms = 0.0;   // loop window: engine + two alignments
  double optimise_ms = 0.0;  // pose graph solve(s)
  int graph_nodes = 0, graph_edges = 0;
};

struct LoopClosureStats {
  std::uint64_t keyframes = 0;
  std::uint64_t revisits = 0;            // keyframes with a verified revisit candidate
  std::uint64_t proximity_revisits = 0;  // ... of them found by proximity
  std::uint64_t proximity_checks = 0;    // covisibility tests run (max_proximity_checks each)
  std::uint64_t loop_windows = 0;        // measured through the engine
  std::uint64_t accepted = 0;
  std::uint64_t rejected = 0;
  double descriptor_ms = 0.0;  // the last keyframe's revisit descriptor + search
  // Keyframes left out because they are not newer (stamp and id) than the last one taken: the
  // pipeline can emit a frame that waited (for TF, say) after newer ones.
  std::uint64_t out_of_order = 0;
};

// Loop closure over the pipeline's outputs, engine-independent. For every accepted window:
//   outputs -> keyframe store + pose graph node (odometry edge to the previous keyframe) ->
//   revisit detector -> loop window (keyframes around both places through the same engine) ->
//   aligned to both sides through their stored anchors -> loop edge -> Ceres solve.
// One node per keyframe, S_W_k = its emitted pose (scale 1): a solve may also re-scale a
// keyframe's neighbourhood (scale drift). Loops are closed within a segment only: a new
// segment starts a new graph component.
//
// The loop edge: side A's alignment S_W_L^A and side B's S_W_L^B place the same loop window
// through each side; were the chain consistent they would agree. S_a_b = S_W_a^-1 S_W_L^A
// (S_W_L^B)^-1 S_W_b says where b is as seen from a's side.
//
// Threading: one thread calls addWindow() (the engine is used there, between the pipeline's
// windows); the accessors belong to it too.
class LoopCloser {
 public:
  using Config = LoopClosureConfig;
  // camera: the keyframe images' calibration when known (the revisit check uses the essential
  // matrix then). The engine is borrowed. Throws carve::Error on an invalid config.
  LoopCloser(const Config& config, stream::WindowEngine& engine,
             std::optional<geometry::PinholeCamera> camera = std::nullopt);

  // Feeds one pipeline result (rejected windows and flushes without outputs are ignored; an
  // output not newer than the last keyframe taken is left out and counted).
  // Returns the loop windows it ran (accepted or rejected). An engine failure in a loop window
  // is a rejected event, never an exception; carve::Cancelled passes through.
  std::vector<LoopEvent> addWindow(const stream::WindowResult& window);
  void reset();  // forget everything (a pipeline reset)

  // The corrected pose of a keyframe (map units), or its emitted one when the graph never
  // moved it; nullopt for an unknown keyframe.
  std::optional<Eigen::Isometry3d> correctedPose(std::int64_t keyframe_id) const;
  // Its Sim(3) correction S_W'_W (identity when unmoved or unknown). Its scale re-scales the
  // keyframe's depth about its camera.
  geometry::Sim3 correction(std::int64_t keyframe_id) const;
  // The newest keyframe's correction: what frames not yet in the graph (the live camera)
  // follow.
  geometry::Sim3 latestCorrection() const;
  // Every keyframe of the current segment with its corrected pose (for republishing a path
  // and re-posing a map after a loop).
  std::map<std::int64_t, Eigen::Isometry3d> correctedPoses() const;
  std::int64_t stampOf(std::int64_t keyframe_id) const;  // -1 when unknown

  const LoopClosureStats& stats() const { return stats_; }
  const PoseGraph& graph() const { return *graph_; }
  const KeyframeStore& store() const { return store_; }
  const Config& config() const { return config_; }

 private:
  void addKeyframe(const stream::FrameOutput& output, int segment);
  // The oldest stored keyframe near keyframe_b in the corrected trajectory that covers what it
  // sees (proximity_candidates), if any.
  std::optional<RevisitCandidate> proximityCandidate(std::int64_t keyframe_b);
  LoopEvent closeLoop(std::int64_t keyframe_b, const RevisitCandidate& candidate,
                      bool by_proximity);
  // Measures the loop; fills event (reason on failure) and returns S_a_b when it holds.
  std::optional<geometry::Sim3> measure(std::int64_t keyframe_a, std::int64_t keyframe_b,
                                        LoopEvent* event);
  void solve(LoopEvent* event);

  const Config config_;
  stream::WindowEngine& engine_;
  const std::optional<geometry::PinholeCamera> camera_;
  std::unique_ptr<RevisitDetector> detector_;  // re-made by reset()
  KeyframeStore store_;
  std::unique_ptr<PoseGraph> graph_;
  LoopClosureStats stats_;
  int segment_ = -1;
  std::optional<std::int64_t> previous_keyframe_;  // of the current segment
  std::int64_t last_stamp_ns_ = std::numeric_limits<std::int64_t>::min();
  std::int64_t last_keyframe_id_ = std::numeric_limits<std::int64_t>::min();
  std::int64_t keyframes_since_loop_ = 0;
  std::map<std::int64_t, std::int64_t> stamps_;  // keyframe id -> stamp, current segment
  std::map<std::int64_t, double> path_length_;   // keyframe id -> distance travelled
};

}  // namespace carve::loop
