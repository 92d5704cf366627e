#include "carve_ros/core/engine/engine_settings.h"

#include <cctype>

namespace carve::engine {
namespace {

constexpr const char* kValidDevices = "cpu, cuda, cuda:N";
constexpr std::size_t kMaxIndexDigits = 4;  // far above any machine; keeps stoi in range

bool isDeviceIndex(const std::string& text) {
  if (text.empty() || text.size() > kMaxIndexDigits) return false;
  if (text.size() > 1 && text[0] == '0') return false;  // LibTorch rejects leading zeros
  for (const char c : text) {
    if (!std::isdigit(static_cast<unsigned char>(c))) return false;
  }
  return true;
}

}  // namespace

const EnumNames<Dtype>& dtypeNames() {
  static const EnumNames<Dtype> names = {
      {"fp32", Dtype::kFp32}, {"bf16", Dtype::kBf16}, {"fp16", Dtype::kFp16}};
  return names;
}

std::string deviceProblem(const std::string& device) {
  static const std::string kCudaPrefix = "cuda:";
  if (device == "cpu" || device == "cuda") return {};
  if (device.rfind(kCudaPrefix, 0) == 0 && isDeviceIndex(device.substr(kCudaPrefix.size()))) {
    return {};
  }
  return "device is '" + device + "'; valid: " + kValidDevices;
}

std::string dtypeProblem(const std::string& dtype, const std::string& device) {
  if (std::string problem = nameProblem("dtype", dtype, dtypeNames()); !problem.empty()) {
    return problem;
  }
  if (dtype == "fp16" && device == "cpu") {
    return "dtype is 'fp16' on device 'cpu'; fp16 needs CUDA: LibTorch's CPU GEMM has no half; "
           "use bf16 or fp32";
  }
  return {};
}

std::string preprocessModeProblem(const std::string& mode) {
  return nameProblem("mode", mode, preprocessModeNames());
}

std::string threadsProblem(int threads) {
  if (threads >= 0) return {};
  return "threads is " + std::to_string(threads) +
         "; valid: 0 (leave the process's thread count alone) or a positive count";
}

}  // namespace carve::engine
