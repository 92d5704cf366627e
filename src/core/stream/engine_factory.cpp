#include "carve_ros/core/stream/engine_factory.h"

#include "carve_ros/core/common/error.h"
#include "carve_ros/core/engine/runner.h"
#include "carve_ros/core/stream/ground_truth_engine.h"
#include "carve_ros/core/stream/network_window_engine.h"

namespace carve::stream {

std::string EngineSpec::validate() const {
  if (kind != "network" && kind != "groundtruth")
    return "engine '" + kind + "' is unknown; valid: network, groundtruth";
  if (kind == "network" && weights.empty())
    return "engine 'network' needs weights (a model.safetensors)";
  if (kind == "groundtruth" && !weights.empty())
    return "engine 'groundtruth' takes no weights (got '" + weights + "')";
  return "";
}

std::unique_ptr<WindowEngine> makeWindowEngine(const EngineSpec& spec) {
  const std::string problem = spec.validate();
  if (!problem.empty()) throw Error(problem);
  if (spec.kind == "groundtruth") {
    GroundTruthEngine::Config config;
    config.corruption = GroundTruthEngine::Corruption::parse(spec.corrupt, &config.random_sim3);
    const std::string invalid = config.validate();
    if (!invalid.empty()) throw Error("groundtruth engine: " + invalid);
    return std::make_unique<GroundTruthEngine>(config);
  }
  engine::RunnerConfig config;
  config.weights = spec.weights;
  config.config = spec.config;
  config.key_mapping = spec.key_mapping;
  config.device = spec.device;
  config.dtype = spec.dtype;
  config.threads = spec.threads;
  config.mode = spec.mode;
  const std::string invalid = config.validate();
  if (!invalid.empty()) throw Error(invalid);
  return std::make_unique<NetworkWindowEngine>(config);
}

}  // namespace carve::stream
