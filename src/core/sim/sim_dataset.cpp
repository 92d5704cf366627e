#include "carve_ros/core/sim/sim_dataset.h"

#include <cmath>
#include <cstdio>

#include "carve_ros/core/common/error.h"
#include "carve_ros/core/sim/camera_path.h"
#include "carve_ros/core/sim/sim_renderer.h"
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
  return config;
}

class SimDataset final : public dataset::Dataset {
 public:
  explicit SimDataset(const SimOptions& options)
      : options_(options),
        renderer_(SimScene(sceneConfig(options)), rendererConfig(options)),
        path_(pathConfig(options)),
        camera_(options.camera()) {}

  std::size_t size() const override { return static_cast<std::size_t>(options_.frames); }

  Frame frame(std::size_t index) const override {
    if (index >= size()) {
      throw Error("sim frame " + std::to_string(index) + " out of range: the dataset has " +
                  std::to_string(size()) + " frames");
    }
    const double time_s = static_cast<double>(index) / options_.fps;
    const Eigen::Isometry3d T_W_C = path_.T_W_C(time_s);
    SimImage image = renderer_.render(camera_, T_W_C);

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

  std::string description() const override {
    return "sim:" + options_.toString() + " (" + std::to_string(size()) + " frames)";
  }

 private:
  SimOptions options_;
  SimRenderer renderer_;
  CameraPath path_;
  geometry::PinholeCamera camera_;
};

}  // namespace

std::unique_ptr<dataset::Dataset> makeSimDataset(const SimOptions& options) {
  const std::string error = options.validate();
  if (!error.empty()) throw Error(error);
  return std::make_unique<SimDataset>(options);
}

std::unique_ptr<dataset::Dataset> makeSimDataset(const std::string& options) {
  return makeSimDataset(parseSimOptions(options));
}

}  // namespace carve::sim
