#pragma once

#include <string>

#include "carve_ros/core/common/enum_names.h"
#include "carve_ros/core/engine/preprocess_config.h"

namespace carve::engine {

// The names a user writes for the network's settings (a ROS parameter, a CLI flag, a
// RunnerConfig field), each from one table, so that the Runner, the engine factory and the
// nodelet accept exactly the same set. Torch-free. Every *Problem() returns "" for a valid value,
// else an error that starts with the setting's name as the user writes it, e.g.
// "device is 'gpu'; valid: cpu, cuda, cuda:N" (the ROS layer puts its "~" in front).

// Backbone precision; the heads always run in float32.
enum class Dtype { kFp32, kBf16, kFp16 };
const EnumNames<Dtype>& dtypeNames();  // fp32, bf16, fp16

// "<setting> is '<value>'; valid: <the names of the table>", for any names table.
template <typename E>
std::string invalidNameMessage(const std::string& setting, const std::string& value,
                               const EnumNames<E>& names) {
  std::string valid;
  for (const auto& entry : names) valid += (valid.empty() ? "" : ", ") + entry.first;
  return setting + " is '" + value + "'; valid: " + valid;
}

// "" when `name` is in `names`, else invalidNameMessage().
template <typename E>
std::string nameProblem(const std::string& setting, const std::string& name,
                        const EnumNames<E>& names) {
  for (const auto& entry : names) {
    if (entry.first == name) return {};
  }
  return invalidNameMessage(setting, name, names);
}

// cpu, cuda, or cuda:N with N a non-negative integer written without leading zeros (what
// LibTorch's device parser accepts). Whether that GPU exists is checked when the Runner loads.
std::string deviceProblem(const std::string& device);

// One of dtypeNames(); fp16 needs a CUDA device (LibTorch's CPU GEMM has no half).
std::string dtypeProblem(const std::string& dtype, const std::string& device);

// One of preprocessModeNames().
std::string preprocessModeProblem(const std::string& mode);

// CPU threads: >= 0 (0 = leave the process's setting alone).
std::string threadsProblem(int threads);

}  // namespace carve::engine
