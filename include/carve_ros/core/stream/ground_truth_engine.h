#pragma once

#include <atomic>
#include <cstddef>
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "carve_ros/core/geometry/sim3.h"
#include "carve_ros/core/stream/window_engine.h"

namespace carve::stream {

// `engine: groundtruth`: turns the frames' ground truth (depth_m, T_W_C, camera) into a
// WindowPrediction the way the network reports one, so the whole pipeline runs on real data
// without weights:
// - maps at network resolution (crop mode: width 518, height round(h*518/w/14)*14 half to even,
//   centre-cropped to 518; PreprocessInfo filled as the engine's preprocessing does), depth
//   sampled nearest at the original pixel ((u + offset_x) / scale_x, (v + offset_y) / scale_y);
// - window-local world = the first frame's camera; scale normalised as VGGT's training targets
//   are: the mean distance of the window's valid points (frame 0's camera frame) to the origin
//   is 1;
// - intrinsics from the field of view with the principal point at the image centre, as the
//   network decodes them: a ground-truth camera with an off-centre principal point is only
//   approximated (its FoV is kept, its principal point is not);
// - world_points = depth unprojected with the reported camera and pose (so the point head agrees
//   with depth + camera); confidences synthetic (see Config).
// Optional corruption, deterministic per seed and window (the window's first frame index and
// size), and a random per-window Sim(3) on top (on by default whenever any corruption is set).
// Per-frame noise (trans, rot, depth) does not accumulate much when windows are chained; the
// drift keys err per window in the smooth, systematic way a network does: the poses bend away
// from the truth across the window (drift_rot) and its translations are too long or too short
// for its depth (drift_scale), while the depth stays that of each frame's true camera. They draw
// from a stream of their own, so setting them leaves every other draw as it was.
class GroundTruthEngine : public WindowEngine {
 public:
  struct Corruption {
    double depth_rel_noise = 0.0;    // per-pixel Gaussian, relative: d * (1 + N(0, sigma))
    double trans_noise_m = 0.0;      // per-frame position noise, RMS norm in metres (frame 0 exact)
    double rot_noise_deg = 0.0;      // per-frame orientation noise, RMS angle in degrees
    double fov_rel_error = 0.0;      // per window, both axes: fov * (1 +- e), random sign
    double holes_fraction = 0.0;     // 14x14 patches whose depth is unknown: filled, conf floor
    double low_conf_fraction = 0.0;  // patches with extra depth error (x U(0.7, 1.3)), low conf
    double outlier_fraction = 0.0;   // patches with gross error (x U(0.5, 2)) and normal conf
    // Per window, in the first camera's frame L: frame k of n is rotated about L's origin by
    // k / (n - 1) * drift_rot degrees, about one axis drawn per window (frame 0 stays exact).
    double drift_rot_deg = 0.0;
    // Per window: translations in L times (1 +- drift_scale), the sign drawn per window; depth
    // is not scaled, so the trajectory's scale disagrees with the depth's by that factor.
    double drift_scale_rel = 0.0;
    std::uint64_t seed = 0;

    bool any() const;
    std::string validate() const;
    // "depth=0.02,trans=0.01,rot=0.5,fov=0.03,holes=0.05,lowconf=0.1,outliers=0.05,
    // drift_rot=0.5,drift_scale=0.02,seed=N" plus "sim3=0|1" (returned through `random_sim3`);
    // "" = exact. Throws carve::Error naming an unknown key (listing the valid ones) or a bad
    // value. toString() writes every key but sim3, each number in the fewest digits that parse
    // back to it.
    static Corruption parse(const std::string& text, std::optional<bool>* random_sim3 = nullptr);
    std::string toString() const;
  };

  struct Config {
    Corruption corruption;
    std::optional<bool> random_sim3;  // unset: on exactly when corruption.any()
    double sim3_min_scale = 0.5;      // log-uniform scale in [min, max]
    double sim3_max_scale = 2.0;
    double sim3_max_rotation_deg = 180.0;  // uniform axis, uniform angle in [0, max]
    double sim3_max_translation = 1.0;     // per axis, in normalised window units
    int target_width_px = 518;
    int patch_size_px = 14;
    float confidence_valid = 20.0f;  // depth_conf / world_points_conf where depth is known
    float confidence_low = 1.5f;     // low-confidence patches
    float confidence_hole = 1.05f;   // ground-truth holes and hole patches (the 1 + exp floor)

    bool randomSim3() const { return random_sim3.value_or(corruption.any()); }
    std::string validate() const;
  };

  // What predict() applied to the last window, for tests and reports.
  struct WindowTruth {
    double normalisation_m = 1.0;  // mean point distance divided out (metres)
    double fov_factor = 1.0;       // reported fov / true fov
    geometry::Sim3 S_out_W;        // maps metric world points to the reported window frame
    Eigen::Vector3d drift_axis = Eigen::Vector3d::UnitZ();  // unit, in the first camera's frame
    double drift_scale = 1.0;  // reported translations / true ones, relative to the depth
  };

  explicit GroundTruthEngine(const Config& config);
  engine::WindowPrediction predict(const std::vector<Frame>& frames) override;
  std::string name() const override { return "groundtruth"; }
  // predict() throws carve::Cancelled at its next check (its start and between frames).
  void cancel() override { cancelled_.store(true); }
  void clearCancel() override { cancelled_.store(false); }
  const WindowTruth& lastWindow() const { return last_; }
  const Config& config() const { return config_; }

 private:
  void checkCancel(const char* stage, std::size_t frame) const;

  const Config config_;
  WindowTruth last_;
  std::atomic<bool> cancelled_{false};
  // The window's known depths for their median, kept from window to window (~13 MB of fresh
  // pages per window otherwise).
  std::vector<float> known_depths_;
};

}  // namespace carve::stream
