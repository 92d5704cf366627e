#pragma once

#include <string>

namespace carve::engine {

// What a TensorRunner / Runner loads and how it runs. Torch- and OpenCV-free.
struct RunnerConfig {
  std::string weights;         // model.safetensors (required)
  std::string config;          // config.json; "" = VGGT-1B defaults
  std::string key_mapping;     // optional JSON key mapping (weights.h documents the format)
  std::string device = "cpu";  // cpu | cuda | cuda:N (engine_settings.h)
  std::string dtype = "fp32";  // backbone precision: fp32 | bf16 | fp16 (CUDA only); heads fp32
  std::string mode = "crop";   // preprocessing: crop | pad (used by the image facade, runner.h)
  // Process-wide CPU settings, applied when the runner loads (cpu_runtime.h says why they are
  // opt-in): threads > 0 sets LibTorch's and OpenBLAS's thread counts, 0 leaves the process's;
  // tune_allocator keeps freed memory in glibc's heap (faster forwards, never returned).
  int threads = 0;
  bool tune_allocator = false;

  std::string validate() const;  // empty = ok; checks names and that the files exist
  // For a program that owns its process (the CLI tools): threads 0 becomes every core and the
  // allocator is tuned, as the tools always ran. Not for a shared nodelet manager.
  void useWholeProcess();
};

}  // namespace carve::engine
