#pragma once

#include <cstdint>
#include <memory>
#include <optional>
#include <string>

#include "carve_ros/core/dataset/dataset.h"
#include "carve_ros/core/geometry/lens_distortion.h"
#include "carve_ros/core/sim/camera_path.h"
#include "carve_ros/core/sim/sim_options.h"
#include "carve_ros/core/sim/sim_renderer.h"

namespace carve::sim {

// The built-in scene as a dataset (makeSimDataset below builds one from an option string).
// Frames' ground-truth camera is the pinhole K; with distortion=... the images are those of
// that lens, which distortion() exposes (frame.h has no place for it yet).
class SimDataset final : public dataset::Dataset {
 public:
  explicit SimDataset(const SimOptions& options);  // throws carve::Error if !options.validate()

  std::size_t size() const override { return static_cast<std::size_t>(options_.frames); }
  Frame frame(std::size_t index) const override;
  std::string description() const override;

  // The lens the images were rendered through; nullopt for an ideal pinhole (distortion=none).
  std::optional<geometry::LensDistortion> distortion() const;
  const SimOptions& options() const { return options_; }
  const CameraPath& path() const { return path_; }  // T_W_C at any time (frame i: i / fps)

 private:
  SimOptions options_;
  SimRenderer renderer_;
  CameraPath path_;
  geometry::PinholeCamera camera_;
  geometry::LensDistortion lens_;
};

// The built-in synthetic scene as a dataset: options "frames=60,width=640,height=480,..."
// (empty = defaults). Throws carve::Error naming an unknown or invalid option.
//
// Frame i is rendered on demand (deterministically) at time i / fps along the camera path;
// its stamp is kStartStamp_ns + i / fps, its name "sim/000123", and its ground truth holds
// depth_m (z-depth, NaN = nothing hit), T_W_C (optical frame to world, z up) and the camera.
std::unique_ptr<dataset::Dataset> makeSimDataset(const std::string& options);
std::unique_ptr<dataset::Dataset> makeSimDataset(const SimOptions& options);

// Stamps start at 1 s, not 0: ROS reads a zero stamp as "latest" in TF look-ups.
constexpr std::int64_t kStartStamp_ns = 1000000000;

}  // namespace carve::sim
