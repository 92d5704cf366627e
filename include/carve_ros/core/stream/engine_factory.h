#pragma once

#include <memory>
#include <string>

#include "carve_ros/core/common/enum_names.h"
#include "carve_ros/core/stream/window_engine.h"

namespace carve::stream {

enum class EngineKind { kNetwork, kGroundTruth };
const EnumNames<EngineKind>& engineKindNames();  // network, groundtruth

// What the nodelet and the offline tool need to build an engine; one place decides which
// implementation a name means and which names are valid (the names tables of engineKindNames()
// and engine/engine_settings.h). Torch-free.
struct EngineSpec {
  std::string kind = "network";  // engineKindNames()
  // network
  std::string weights;         // model.safetensors
  std::string config;          // config.json ("" = VGGT-1B)
  std::string key_mapping;     // optional JSON key mapping
  std::string device = "cpu";  // cpu | cuda | cuda:N
  std::string dtype = "fp32";  // fp32 | bf16 | fp16 (cuda only)
  std::string mode = "crop";   // preprocessing: crop | pad
  // Run the point head (engine::RunnerConfig::point_head). Its world points feed only the
  // depth/point consistency check (FrameOutputConfig::use_consistency) and calibration's
  // re-expression of them: a pipeline with use_consistency false should set this false too, which
  // saves a whole second DPT head per window. Off: world_points empty, consistency skipped
  // (every pixel counts as consistent, consistent_fraction 1). Ignored by groundtruth.
  bool point_head = true;
  // Process-wide settings, opt-in because a nodelet manager shares its process with other
  // nodelets (engine/cpu_runtime.h says why): threads > 0 sets LibTorch's and OpenBLAS's thread
  // counts for the whole process, 0 leaves them as they are (the nodelet default);
  // tune_allocator keeps freed memory in glibc's heap (faster CPU forwards; the process never
  // returns that memory), for programs that own their process.
  int threads = 0;
  bool tune_allocator = false;
  // groundtruth
  std::string corrupt;  // "depth=0.02,trans=0.01,rot=0.5,fov=0.03,seed=N" ("" = exact)

  // "" when every field is valid, else one error starting with the field's name as the user
  // writes it (the ROS parameter / CLI flag name), e.g. "device is 'gpu'; valid: cpu, cuda,
  // cuda:N" or "engine is 'magic'; valid: network, groundtruth". Checks names and values only,
  // not the file system (makeWindowEngine reports a missing weights file).
  std::string validate() const;
  // The kind as an enum; throws carve::Error listing the names when `kind` is unknown.
  EngineKind engineKind() const;
  // For a program that owns its process (the CLI tools): threads 0 becomes every core and the
  // allocator is tuned, as the tools always ran. Not for a shared nodelet manager.
  void useWholeProcess();
};

// Throws carve::Error naming the problem (EngineSpec::validate(), a missing weights file, a bad
// checkpoint or config).
std::unique_ptr<WindowEngine> makeWindowEngine(const EngineSpec& spec);

}  // namespace carve::stream
