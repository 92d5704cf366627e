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
  // Run the point head: world_points / world_points_conf, a second DPT head as costly as the
  // depth head (VGGT-1B, 2 frames 252x182: 9 % of the FLOPs, 2-4 % of the CPU time). false skips
  // it and leaves them empty (undefined tensors, empty cv::Mats); depth, confidences and cameras
  // are bit for bit those of the full forward. The only consumers are the streaming layer's
  // depth/point consistency check (FrameOutputConfig::use_consistency; without points every
  // pixel counts as consistent) and calibration's re-expression of the points: a pipeline with
  // use_consistency false can skip it.
  bool point_head = true;
  // CPU threads of each forward: > 0 that many, 0 every core (hardwareThreads()). Set for the
  // forward's own thread only (CpuThreadsScope), so the other threads of a shared nodelet manager
  // keep theirs. tune_allocator (process-wide, opt-in: cpu_runtime.h) keeps freed memory in
  // glibc's heap (faster forwards, never returned).
  int threads = 0;
  bool tune_allocator = false;

  std::string validate() const;  // empty = ok; checks names and that the files exist
  // For a program that owns its process (the CLI tools): threads 0 becomes every core and the
  // allocator is tuned, as the tools always ran. Not for a shared nodelet manager.
  void useWholeProcess();
};

}  // namespace carve::engine
