#include "carve_ros/core/sim/sim_dataset.h"

#include <cmath>
#include <cstdio>

#include "carve_ros/core/common/error.h"
#include "carve_ros/core/sim/sim_scene.h"

namespace carve::sim {
namespace {

SimScene::Config sceneConfig(const SimOptions& options) {
  SimScene::Config config;
  config.seed = options.seed;
  return config;
}

SimRenderer::Config rendererConfig(const SimOptions& options) {
  SimRenderer::Config config;
  config.supersample = options.supersample;
  config.threads = options.threads;
  config.surface_ids = false;  // frames carry no surface ids
  return config;
}

CameraPath::Config pathConfig(const SimOptions& options) {
  CameraPath::Config config;
  config.kind = options.path;
  config.speed_mps = options.speed;
  const double deg = 3.14159265358979323846 / 180.0;
  config.tilt_rad = options.tilt_deg * deg;
  config.roll_rad = options.roll_deg * deg;
  return config;
}

const SimOptions& validated(const SimOptions& options) {
  const std::string error = options.validate();
  if (!error.empty()) throw Error(error);
  return options;
}

}  // namespace

SimDataset::SimDataset(const SimOptions& options)
    : options_(validated(options)),
      renderer_(SimScene(sceneConfig(options)), rendererConfig(options)),
      path_(pathConfig(options)),
      camera_(options.camera()),
      lens_(options.lensDistortion()) {}

Frame SimDataset::frame(std::size_t index) const {
  if (index >= size()) {
    throw Error("sim frame " + std::to_string(index) + " out of range: the dataset has " +
                std::to_string(size()) + " frames");
  }
  const double time_s = static_cast<double>(index) / options_.fps;
  const Eigen::Isometry3d T_W_C = path_.T_W_C(time_s);
  SimImage image = renderer_.render(camera_, T_W_C, lens_);

  Frame frame;
  frame.index = static_cast<std::int64_t>(index);
  frame.stamp_ns = kStartStamp_ns + std::llround(time_s * 1e9);
  char name[32];
  std::snprintf(name, sizeof(name), "sim/%06zu", index);
  frame.name = name;
  frame.rgb = image.rgb;
  frame.ground_truth.depth_m = image.depth_m;
  frame.ground_truth.T_W_C = T_W_C;
  frame.ground_truth.camera = camera_;
  return frame;
}

std::string SimDataset::description() const {
  return "sim:" + options_.toString() + " (" + std::to_string(size()) + " frames)";
}

std::optional<geometry::LensDistortion> SimDataset::distortion() const {
  if (lens_.model == geometry::LensDistortion::Model::kNone) return std::nullopt;
  return lens_;
}

std::unique_ptr<dataset::Dataset> makeSimDataset(const SimOptions& options) {
  return std::make_unique<SimDataset>(options);
}

std::unique_ptr<dataset::Dataset> makeSimDataset(const std::string& options) {
  return makeSimDataset(parseSimOptions(options));
}

}  // namespace carve::sim
