#include "carve_ros/core/stream/engine_factory.h"

#include "carve_ros/core/common/error.h"
#include "carve_ros/core/engine/cpu_runtime.h"
#include "carve_ros/core/engine/engine_settings.h"
#include "carve_ros/core/engine/runner.h"
#include "carve_ros/core/stream/ground_truth_engine.h"
#include "carve_ros/core/stream/network_window_engine.h"

namespace carve::stream {
namespace {

// Throws carve::Error for a bad corruption string or out-of-range values.
GroundTruthEngine::Config groundTruthConfig(const std::string& corrupt) {
  GroundTruthEngine::Config config;
  config.corruption = GroundTruthEngine::Corruption::parse(corrupt, &config.random_sim3);
  const std::string invalid = config.validate();
  if (!invalid.empty()) throw Error("groundtruth engine: " + invalid);
  return config;
}

}  // namespace

const EnumNames<EngineKind>& engineKindNames() {
  static const EnumNames<EngineKind> names = {{"network", EngineKind::kNetwork},
                                              {"groundtruth", EngineKind::kGroundTruth}};
  return names;
}

std::string EngineSpec::validate() const {
  if (std::string problem = engine::nameProblem("engine", kind, engineKindNames());
      !problem.empty()) {
    return problem;
  }
  const bool network = engineKind() == EngineKind::kNetwork;
  // The names are checked for both kinds (a typo is a typo); fp16 on cpu only matters to the
  // network.
  for (const std::string& problem :
       {engine::deviceProblem(device),
        network ? engine::dtypeProblem(dtype, device)
                : engine::nameProblem("dtype", dtype, engine::dtypeNames()),
        engine::preprocessModeProblem(mode), engine::threadsProblem(threads)}) {
    if (!problem.empty()) return problem;
  }
  if (network) {
    if (weights.empty()) {
      return "weights is empty: engine network needs a model.safetensors (or use engine "
             "groundtruth)";
    }
    return {};
  }
  if (!weights.empty()) return "weights is '" + weights + "'; engine groundtruth takes none";
  try {
    groundTruthConfig(corrupt);
  } catch (const Error& e) {
    return std::string("corrupt is '") + corrupt + "': " + e.what();
  }
  return {};
}

EngineKind EngineSpec::engineKind() const {
  return enumFromName(engineKindNames(), kind, "engine");
}

void EngineSpec::useWholeProcess() {
  if (threads == 0) threads = engine::hardwareThreads();
  tune_allocator = true;
}

std::unique_ptr<WindowEngine> makeWindowEngine(const EngineSpec& spec) {
  const std::string problem = spec.validate();
  if (!problem.empty()) throw Error(problem);
  if (spec.engineKind() == EngineKind::kGroundTruth) {
    return std::make_unique<GroundTruthEngine>(groundTruthConfig(spec.corrupt));
  }
  engine::RunnerConfig config;
  config.weights = spec.weights;
  config.config = spec.config;
  config.key_mapping = spec.key_mapping;
  config.device = spec.device;
  config.dtype = spec.dtype;
  config.mode = spec.mode;
  config.point_head = spec.point_head;
  config.threads = spec.threads;
  config.tune_allocator = spec.tune_allocator;
  const std::string invalid = config.validate();
  if (!invalid.empty()) throw Error(invalid);
  return std::make_unique<NetworkWindowEngine>(config);
}

}  // namespace carve::stream
