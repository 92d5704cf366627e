#pragma once

#include <cstddef>
#include <cstdint>
#include <deque>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include <Eigen/Geometry>

#include "carve_ros/core/geometry/sim3.h"
#include "carve_ros/core/geometry/up_estimator.h"
#include "carve_ros/core/loop/loop_closer.h"
#include "carve_ros/core/stream/map_alignment.h"
#include "carve_ros/core/stream/pipeline.h"

namespace carve::loop {

struct MapBuilderConfig {
  stream::MapAlignment alignment = stream::MapAlignment::kGravity;
  bool loop_closure = true;
  // Re-estimate the map's up as it grows and re-level (gravity map frames only, and never when
  // the chain's up came from an accelerometer: the IMU takes precedence).
  bool relevel = true;
  // The keyframes' calibration (Frame::calibration) is known: the loop closer's revisit check
  // uses the essential matrix with it.
  bool use_calibration = false;
  LoopClosureConfig loop;
  geometry::UpEstimatorConfig level;
  // Keyframes remembered for re-posing after a correction; older ones keep their pose.
  std::size_t max_keyframes = 100000;

  std::string validate() const;  // empty when valid, else which field and why
};

// One keyframe in the map frame.
struct MapKeyframe {
  std::int64_t keyframe_id = 0;
  std::int64_t stamp_ns = 0;
  Eigen::Isometry3d T_map_C = Eigen::Isometry3d::Identity();
};

// A global correction of the current chain's past: what consumers re-pose.
struct MapCorrectionEvent {
  enum class Kind { kLoop, kLevel } kind = Kind::kLoop;
  LoopEvent loop;  // kLoop: the accepted loop
  // kLevel: the rotation applied to the map (about its own origin) and the evidence for it.
  double level_deg = 0.0;
  double level_ms = 0.0;
  int supporting_keyframes = 0, level_keyframes = 0;
  std::vector<MapKeyframe> keyframes;  // every keyframe moved, with its corrected pose
};

// The one bridge from the pipeline's window results to map-frame poses, used by CarveNodelet and
// `carve offline` alike (cartographer_ros's MapBuilderBridge role): the map anchor (where the
// map frame sits on each chain), the loop closer (pose graph) and the re-levelling (UpEstimator),
// composed the same way for both:
//
//   T_map_C = R_level * T_map_chain * S(T_W_C)
//
// with T_W_C the pipeline's pose in its chain frame, S the loop closer's correction (the
// keyframe's own once it is in the graph, the newest keyframe's for a frame not yet in it),
// T_map_chain fixed by the chain's first window and R_level the re-levelling so far (identity
// until the up estimate moved past the threshold). A new chain (a reset, a broken chain) starts a
// new anchor, level and correction. One thread calls everything (the pipeline's worker).
class MapBuilder {
 public:
  using Config = MapBuilderConfig;
  // The engine is borrowed (loop windows run through it). Throws carve::Error on a bad config.
  MapBuilder(const Config& config, stream::WindowEngine& engine);
  ~MapBuilder();

  // Before a window is published: fixes the map frame when `window` starts a chain (see
  // MapAnchor::observe for the optional odometry and accelerometer inputs). Returns true when
  // it anchored now.
  bool anchor(const stream::WindowResult& window,
              const std::optional<Eigen::Isometry3d>& T_odom_first_camera = std::nullopt,
              const std::optional<Eigen::Vector3d>& up_in_first_camera = std::nullopt);
  const stream::MapAnchor& mapAnchor() const { return anchor_; }

  // The map <- camera pose to publish now for one of the window's frames.
  Eigen::Isometry3d mapPose(const stream::FrameOutput& frame) const;

  struct Update {
    std::vector<LoopEvent> loops;                 // every loop window run, accepted or not
    std::vector<MapCorrectionEvent> corrections;  // in the order they were applied
    std::uint64_t keyframes_skipped = 0;  // left out of the graph (not newer, see LoopCloser)
  };
  // After the window's outputs went out: remembers its keyframes as published, closes loops,
  // re-levels. An accepted loop and a re-level each give one correction of every keyframe they
  // moved (a loop: the graph's keyframes; a re-level: every remembered keyframe of the chain).
  // carve::Cancelled passes through; other failures of the loop closer throw carve::Error after
  // the window's keyframes were remembered.
  Update addWindow(const stream::WindowResult& window);

  // Every remembered keyframe (all chains, oldest first) at its current map pose.
  std::vector<MapKeyframe> keyframes() const;
  // The current chain's re-levelling rotation (identity until one happened).
  Eigen::Matrix3d levelRotation() const {
    return chains_.empty() ? Eigen::Matrix3d::Identity() : chains_.back().R_level;
  }
  // nullptr when loop closure is off or no window came yet.
  const LoopCloser* loopCloser() const { return loop_.get(); }
  const geometry::UpEstimator* upEstimator() const { return level_.get(); }
  const Config& config() const { return config_; }

  // Forgets everything (a pipeline reset): the next window anchors a new map.
  void reset();

 private:
  struct Record {
    std::int64_t keyframe_id = 0, stamp_ns = 0;
    std::uint64_t chain = 0;
    Eigen::Isometry3d T_W_C_published;  // S(T_W_C) as published, in the chain frame
  };
  struct Chain {
    Eigen::Isometry3d T_map_chain = Eigen::Isometry3d::Identity();
    Eigen::Matrix3d R_level = Eigen::Matrix3d::Identity();
    // map <- chain frame with the re-levelling: R_level * T_map_chain.
    Eigen::Isometry3d levelled() const;
  };
  // The record's pose in its chain frame after every loop correction so far.
  Eigen::Isometry3d chainPose(const Record& record) const;
  Eigen::Isometry3d mapPoseOf(const Record& record) const;
  bool levelling() const;
  void closeLoops(const stream::WindowResult& window, Update* update);
  void level(const stream::WindowResult& window, Update* update);
  void startChain();

  Config config_;
  stream::WindowEngine& engine_;
  stream::MapAnchor anchor_;
  std::unique_ptr<LoopCloser> loop_;              // made at the first window (its calibration)
  std::unique_ptr<geometry::UpEstimator> level_;  // when config_.relevel
  geometry::Sim3 S_latest_;                       // for frames not in the graph yet
  // By chain number, the current one last (small: one per reset or broken chain).
  std::vector<Chain> chains_;
  std::deque<Record> records_;
};

}  // namespace carve::loop
