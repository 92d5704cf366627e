#pragma once

#include <cstddef>
#include <cstdint>
#include <deque>
#include <optional>
#include <string>
#include <unordered_map>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <opencv2/core.hpp>

#include "carve_ros/core/geometry/pinhole_camera.h"

namespace carve::geometry {

// Re-estimates the map's up direction from the horizontal surfaces of every keyframe so far, so
// that a map levelled from its first window alone (stream::MapAnchor, kGravity from images) can
// be re-levelled once the map shows more floor and table tops than that window did.
//
// An IMU takes precedence: when the map's up came from an accelerometer (MapAnchor::upSource()
// == "imu"), the caller does not re-level from images. Nothing here knows about IMUs; simply do
// not act on proposeRelevel() then.
//
// Evidence. Each keyframe's depth gives surface normals (inverse depth box-smoothed, then central
// differences: exact on planes; with the ground-truth engine's 2 % per-pixel depth noise the
// estimate stays within 0.2 degrees on a synthetic room). Each normal is weighted by its pixel's
// footprint on the surface, depth^2 cos(ray off-axis) / (fx fy |cos(incidence)|), times the pixel's
// confidence, and the weights of one keyframe are normalised to sum to 1: a keyframe counts as one
// "keyframe-equivalent" of surface whatever its depth units or its window's scale. The keyframe
// keeps only a sphere histogram of those normals in its own camera frame (cube map, per bin the
// weighted sum of the unit normals and the weight), so a pose update or a global rotation
// re-expresses it exactly.
//
// Estimate. All keyframes' bins, rotated into W, are searched for the direction within
// search_cap_deg of the current up that the most weight lies within mode_cone_deg of, then
// mean-shifted to the centre of that mode (refineUpWithNormals' rule, over the whole map and
// weighted). Cameras are taken to be held upright (upright_cameras, the default): a normal
// counts only for the up it faces (floors and table tops are seen from above; ceilings do not
// count), and a direction is a candidate only when at least min_upright_fraction of the live
// keyframes have their image-up axis (-y) at least upright_margin_deg above the plane it is the
// normal of. That is what tells the counter under a camera pitched 60 degrees down from the wall
// in front of it (whose normal, facing that camera, points against its image-up), so the cap can
// be wide enough (72 degrees) to level a first window that far off. Without it, the sign is
// ignored (floors, table tops and ceilings agree) and walls must stay outside the cap: the map
// then must not be tilted by more than 45 - mode_cone_deg, set search_cap_deg to 45. Vanishing
// directions are not used.
//
// Memory. A keyframe costs 16 bytes per kept bin (at most max_bins_per_keyframe: 1 KB at the
// default 64) plus ~140 bytes of pose and bookkeeping: 1160 bytes measured on 7-Scenes. Beyond
// max_keyframes, the oldest keyframe is folded into one fixed W-frame histogram (6 * 32^2 bins,
// 96 KB): its evidence stays and follows applyCorrection(), but updatePose() can no longer move
// it. So memory is bounded by max_keyframes * ~1.2 KB + 96 KB (~6 MB at the default 5000),
// however long the run. estimate() gathers every live bin and searches the whole cap, so its
// cost grows with both: 3.8 ms per keyframe on average over the loop data's 250 with the 72
// degree cap (~2 ms with 45; ~9 ms at 5000 keyframes then), one core of this machine; call
// proposeRelevel() once per keyframe or less.
//
// Use: W is the published map frame (T_map_C = T_map_chain * T_chain_C). When proposeRelevel()
// gives R, the caller re-poses the map by it through the loop-closure correction path
// (T_map_chain <- R * T_map_chain: trajectory, path, TF, OctoMap) and calls applyCorrection(R).
//
// Not thread-safe: one owner calls everything (estimate() caches its result).
struct UpEstimatorConfig {
  // The map frame's up axis in W, onto which a re-level brings the estimate (REP 103: a
  // gravity-aligned map has z up). Any non-zero vector; normalised.
  Eigen::Vector3d current_up_W = Eigen::Vector3d::UnitZ();

  // Normals. A sample every pixel_stride pixels; inverse depth box-filtered over
  // (2 smoothing_radius_px + 1)^2 pixels (0: none), of which at least min_valid_fraction must be
  // valid; central differences over +-normal_baseline_px. A sample is dropped on a depth edge
  // (|w(+-b) - w| > max_relative_step * w, w = 1 / depth) or a crease (|w(+b) + w(-b) - 2 w| >
  // max_relative_curvature * w; 0 on any plane). Defaults suit 518-wide network depth.
  int pixel_stride = 4;
  int smoothing_radius_px = 4;
  int normal_baseline_px = 8;
  double min_valid_fraction = 0.8;
  double max_relative_step = 0.25;
  double max_relative_curvature = 0.03;
  // Weights. Pixels with confidence below min_confidence_ratio * the keyframe's median are
  // dropped (the aligner's mask); |cos(incidence)| is clamped to min_incidence_cos in the
  // footprint, so a grazing floor counts at most 1 / 0.25 = 4 times a facing one.
  double min_confidence_ratio = 0.1;
  double min_incidence_cos = 0.25;

  // Summary per keyframe: a cube map of sphere_bins_per_face^2 bins per face (16: ~5.6 degrees
  // at a face's centre), of which the max_bins_per_keyframe heaviest are kept (on 7-Scenes a
  // keyframe fills ~420 bins; keeping 32, 64, 128 or all of them gave the same estimates within
  // 0.01 degrees, as the light bins are scattered noise).
  int sphere_bins_per_face = 16;
  int max_bins_per_keyframe = 64;
  // Live keyframes (re-posable); older ones are folded into the fixed histogram (see Memory).
  int max_keyframes = 5000;

  // Search: the mode is looked for within search_cap_deg of current_up_W, as the direction the
  // most weight lies within mode_cone_deg of.
  double search_cap_deg = 72.0;
  double mode_cone_deg = 5.0;
  // The upright-camera prior (see Estimate above).
  bool upright_cameras = true;
  double min_upright_fraction = 0.9;
  double upright_margin_deg = 5.0;

  // Re-level when the estimate is more than relevel_threshold_deg from current_up_W and well
  // supported: at least min_keyframes keyframes, min_supporting_keyframes of them with at least
  // min_keyframe_fraction of their surface in the mode, and min_support keyframe-equivalents of
  // horizontal surface in all. 3 degrees: above the estimate's own error on real data (7-Scenes,
  // noisy depth and poses: 0.1-2.6 degrees after 10 keyframes, <= 0.3 after 100) and below what a
  // 2D projection or a user notices; a re-level re-poses the whole map, so it should happen once,
  // not every keyframe (the residual, <= 3 degrees, is left in place).
  double relevel_threshold_deg = 3.0;
  int min_keyframes = 10;
  int min_supporting_keyframes = 5;
  double min_keyframe_fraction = 0.02;
  double min_support = 1.0;

  std::string validate() const;  // empty when valid, else which field and why
};

struct UpEstimate {
  // Unit, in current_up_W's hemisphere; current_up_W when no normal lies near the search cap.
  // With next to no support (a scene of walls) it can be anywhere in the cap: judge it by support.
  Eigen::Vector3d up_W = Eigen::Vector3d::UnitZ();
  // Keyframe-equivalents of surface (area- and confidence-weighted) within mode_cone_deg of up_W.
  double support = 0.0;
  int keyframes = 0;                  // live + folded
  int supporting_keyframes = 0;       // live keyframes with >= min_keyframe_fraction in the mode
  double angle_to_current_deg = 0.0;  // between up_W and current_up_W
};

class UpEstimator {
 public:
  using Config = UpEstimatorConfig;
  // Throws carve::Error when config.validate() fails.
  explicit UpEstimator(const Config& config = Config());

  // Adds (or, for a known id, replaces) a keyframe's evidence. depth: CV_32FC1 of the camera's
  // size, any units, NaN / 0 / inf invalid. confidence: CV_32FC1 of the same size (>= 0, larger
  // is better) or empty (all 1). T_W_C: the keyframe's pose in the frame W whose up is checked
  // (only its rotation matters). Throws carve::Error naming the keyframe for a wrong type or
  // size, an invalid camera or a pose that is not a rigid transform; nothing is changed then.
  // An id that was folded (see Memory) and comes again is taken as a new keyframe.
  void addKeyframe(std::int64_t keyframe_id, const cv::Mat& depth, const cv::Mat& confidence,
                   const PinholeCamera& camera, const Eigen::Isometry3d& T_W_C);

  // The keyframe moved in W (e.g. a loop closure): false when the id is unknown or folded.
  // Throws carve::Error for a pose that is not a rigid transform.
  bool updatePose(std::int64_t keyframe_id, const Eigen::Isometry3d& T_W_C);
  bool removeKeyframe(std::int64_t keyframe_id);  // false when unknown or folded
  void reset();                                   // forgets everything (a new map)

  // The caller rotated the whole map, p_W' = R_Wp_W p_W (a re-level, or a loop closure's global
  // part): every stored pose and the folded histogram are re-expressed in W'. current_up_W is the
  // map frame's axis and stays. Throws carve::Error when R_Wp_W is not a rotation.
  void applyCorrection(const Eigen::Matrix3d& R_Wp_W);

  UpEstimate estimate() const;

  // When estimate() is more than relevel_threshold_deg from current_up_W and is supported as the
  // config asks, the minimal rotation R_Wp_W taking up_W onto current_up_W (about their cross
  // product); else nullopt. The caller re-poses the map by it and then calls applyCorrection()
  // with it, after which the estimate is at ~0 degrees and nothing more is proposed until the
  // evidence moves it past the threshold again.
  std::optional<Eigen::Matrix3d> proposeRelevel() const;

  std::size_t liveKeyframes() const { return keyframes_.size(); }
  int foldedKeyframes() const { return folded_keyframes_; }
  std::size_t memoryBytes() const;  // what the summaries hold now (see Memory above)
  const Config& config() const { return config_; }

  // One bin of a normal histogram: sum of weight * unit normal, and the sum of weights.
  struct Bin {
    float sx = 0.0f, sy = 0.0f, sz = 0.0f, weight = 0.0f;
  };

 private:
  struct Keyframe {
    Eigen::Matrix3d R_W_C = Eigen::Matrix3d::Identity();
    std::vector<Bin> bins_C;  // weights normalised by the keyframe's total
  };

  std::vector<Bin> summarise(std::int64_t keyframe_id, const cv::Mat& depth,
                             const cv::Mat& confidence, const PinholeCamera& camera) const;
  void foldOldest();
  void addToFolded(const Eigen::Matrix3d& R_W_C, const std::vector<Bin>& bins);

  const Config config_;
  const Eigen::Vector3d up_W_;  // config_.current_up_W normalised
  std::unordered_map<std::int64_t, Keyframe> keyframes_;
  std::deque<std::int64_t> order_;  // live ids, oldest first
  std::vector<Bin> folded_W_;       // fixed cube map in W; empty until the first fold
  int folded_keyframes_ = 0;
  mutable std::optional<UpEstimate> cached_;
};

}  // namespace carve::geometry
