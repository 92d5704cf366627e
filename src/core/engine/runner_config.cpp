#include "carve_ros/core/engine/runner_config.h"

#include <filesystem>

#include "carve_ros/core/engine/cpu_runtime.h"
#include "carve_ros/core/engine/engine_settings.h"

namespace carve::engine {

std::string RunnerConfig::validate() const {
  namespace fs = std::filesystem;
  if (weights.empty()) return "weights: a model.safetensors path is required";
  if (!fs::is_regular_file(weights)) return "weights: no such file '" + weights + "'";
  if (!config.empty() && !fs::is_regular_file(config)) {
    return "config: no such file '" + config + "'";
  }
  if (!key_mapping.empty() && !fs::is_regular_file(key_mapping)) {
    return "key_mapping: no such file '" + key_mapping + "'";
  }
  for (const std::string& problem : {deviceProblem(device), dtypeProblem(dtype, device),
                                     preprocessModeProblem(mode), threadsProblem(threads)}) {
    if (!problem.empty()) return problem;
  }
  return {};
}

void RunnerConfig::useWholeProcess() {
  if (threads == 0) threads = hardwareThreads();
  tune_allocator = true;
}

}  // namespace carve::engine
