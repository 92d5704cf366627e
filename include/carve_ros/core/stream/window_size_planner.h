#pragma once

// window_size: auto. Chooses the largest network window whose predicted peak memory fits in the
// device's free memory (CPU: MemAvailable and the cgroup limit; CUDA: free VRAM), so that a user
// sees a smaller window and a log line saying why instead of an out-of-memory error.
//
// The model (predictEngineMemory), from the architecture (engine/model_config.h) and the code
// paths of src/core/engine:
//   tokens per frame    P = (H/14)(W/14) + 1 camera + 4 register tokens (1041 at 518x392)
//   weights             backbone (encoder + aggregator) in the dtype, heads in fp32; loading
//                       builds every parameter in fp32 first (4.8 GB for VGGT-1B)
//   aggregator phase    per frame: the kept layers (4 x P x 2C, dtype) + one frame/global block's
//                       transient (~12 P x C: qkv, q/k norms and RoPE copies, MLP hidden 4C and
//                       its GELU); attention itself is tiled (CPU) or fused SDPA (CUDA), so no
//                       frames x tokens score matrix is ever resident: linear in frames
//   heads phase         the kept layers in fp32 for every frame + the outputs, and one DPT
//                       head's feature maps for a chunk of min(S, 8) frames (DptHead chunks by
//                       8), dominated by the full-resolution 128- and 32-channel maps
//                       (~300 MB per frame at 518x392)
// so peak(S) = max(load, resident weights + runtime + max(aggregator(S), heads(S))) and the
// bytes per frame fall once S passes the DPT chunk. The analytic coefficients are scaled by
// factors calibrated on peak RSS measured with carve_bench_engine (measuredPeaks(), below).
//
// Measured on this project's CPU machine (carve_bench_engine --perturb --repeats 1 --warmup 0,
// 2 threads (tiny: 1), the tool's tuned allocator; 518x392 in and out; VGGT-1B has 1.191 B
// parameters, 4542 MiB in fp32), peak RSS in MiB (MB below means MiB):
//   model    dtype  frames  peak RSS  per frame (2->4, 2->8)  predicted
//   vggt-1b  fp32   2       5689                              5774
//   vggt-1b  fp32   4       6749      530                     6878
//   vggt-1b  bf16   2       5534                              5774
//   vggt-1b  bf16   4       6615      541                     6878
//   tiny     fp32   2        371                               471
//   tiny     fp32   8       1227      143                     1481
// (wall time per window on the shared machine: fp32 178 s / 1007 s, bf16 230 s / 485 s.) bf16
// saves little on the CPU: the heads run in fp32 and dominate up to 8 frames, and glibc keeps
// the fp32 weights' memory after the conversion. The model predicts 552 MB per frame up to 8
// frames and 88 MB beyond (VGGT-1B, 518x392, fp32); 518x518 costs ~1.3x. No GPU was lent:
// CUDA uses the same activations with kCudaRuntimeMb and kCudaFragmentation, unmeasured.
//
// Torch-free: the free VRAM comes from the CUDA runtime (libcudart, cudaMemGetInfo) opened at
// run time, so the stream module stays free of Torch and CUDA headers.

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "carve_ros/core/engine/model_config.h"
#include "carve_ros/core/stream/engine_factory.h"

namespace carve::stream {

// What the network costs in memory depends on.
struct EngineMemorySpec {
  engine::ModelConfig model;   // architecture (ModelConfig::named("vggt-1b") by default)
  std::string dtype = "fp32";  // backbone: fp32 | bf16 | fp16 (engine_settings.h)
  std::string device = "cpu";  // cpu | cuda | cuda:N
  int input_width = 518;       // network input, multiples of the patch size
  int input_height = 518;
  // Published outputs (depth, confidence, cloud) per frame; 0 = the network's output size.
  int output_width = 0;
  int output_height = 0;
  // The weights are already loaded (resident, counted in the free memory read now).
  bool weights_loaded = false;

  // "" or the first problem, naming the field.
  std::string validate() const;
};

// The network input of the preprocessing that takes the most memory: 518 wide, and at most
// 518 high (crop mode crops taller images, pad mode pads to a square).
constexpr int kWorstCaseInputSide = 518;
// Output size assumed for "original" resolution when the camera's is not known yet.
constexpr int kAssumedOriginalWidth = 1920;
constexpr int kAssumedOriginalHeight = 1080;

// From what the nodelet and the CLI hold: spec.config ("" = VGGT-1B) is read for the
// architecture (throws carve::Error for a bad file), dtype and device copied; the input is the
// worst case 518x518; `original_output` assumes kAssumedOriginal* outputs.
EngineMemorySpec engineMemorySpec(const EngineSpec& spec, bool original_output);

// Parameters of the architecture, counted from the module constructors (1.191e9 for VGGT-1B).
int64_t parameterCount(const engine::ModelConfig& model);

struct MemoryPrediction {
  double load_bytes = 0;     // peak while the weights are built (fp32)
  double weights_bytes = 0;  // resident after the dtype conversion
  double runtime_bytes = 0;  // the process, LibTorch and the CUDA context, frame-independent
  double aggregator_per_frame = 0;
  double heads_per_frame = 0;      // kept layers in fp32 + outputs, every frame
  double dpt_chunk_per_frame = 0;  // one DPT head's maps, for min(S, chunk) frames
  int dpt_chunk_frames = 8;
  bool weights_loaded = false;  // load_bytes and weights_bytes are then already in use

  // Predicted peak for a window of `frames`, beyond what is already in use.
  double peakBytes(int frames) const;
  // Bytes one more frame costs at `frames` (peakBytes(frames + 1) - peakBytes(frames)).
  double bytesPerFrame(int frames) const;
};

MemoryPrediction predictEngineMemory(const EngineMemorySpec& spec);

struct WindowSizePlannerConfig {
  int overlap = 2;      // window_overlap; the smallest window is overlap + 2
  int max_window = 32;  // largest window considered
  // Kept free: this fraction of the free memory, plus reserve_mb (other processes, the map,
  // fragmentation).
  double safety_fraction = 0.15;
  double reserve_mb = 512.0;

  int minWindow() const { return overlap + 2; }
  std::string validate() const;
};

struct WindowSizePlan {
  int window_size = 0;
  double free_bytes = 0;
  double budget_bytes = 0;     // free less the safety margin
  double predicted_bytes = 0;  // peakBytes(window_size)
  std::string reason;          // one line for the log
};

// The largest window in [minWindow(), max_window] whose predicted peak fits in free_bytes less
// the margin. Throws carve::Error saying how much memory the smallest window needs, how much is
// free and what to change when not even the smallest fits.
WindowSizePlan planWindowSize(const EngineMemorySpec& spec, double free_bytes,
                              const WindowSizePlannerConfig& config);

struct FreeMemory {
  double bytes = 0;
  std::string source;  // "MemAvailable", "cgroup memory.max", "cudaMemGetInfo on cuda:0"
};

// MemAvailable of /proc/meminfo text, in bytes; nullopt when the line is absent or malformed.
std::optional<double> parseMemAvailable(const std::string& meminfo);
// A cgroup limit file's text ("max" or bytes) less its usage file's text; nullopt for no limit.
std::optional<double> cgroupHeadroom(const std::string& limit_text, const std::string& usage_text);
// CPU: the smaller of MemAvailable and the cgroup (v2, else v1) headroom. Throws carve::Error
// when /proc/meminfo cannot be read.
FreeMemory freeCpuMemory();
// CUDA: free VRAM of the device (cuda = cuda:0) through cudaMemGetInfo. Throws carve::Error
// naming what is missing (no libcudart, no GPU) and saying to set a number instead.
FreeMemory freeCudaMemory(const std::string& device);
// By EngineMemorySpec::device.
FreeMemory freeDeviceMemory(const std::string& device);

// Reads the free memory of spec.device and plans; reason includes the source.
WindowSizePlan planWindowSizeForDevice(const EngineMemorySpec& spec,
                                       const WindowSizePlannerConfig& config);

// One measurement of measuredPeaks().
struct MeasuredPeak {
  std::string arch;
  std::string dtype;
  std::string device;
  int frames = 0;
  int width = 0;
  int height = 0;
  double peak_mb = 0;  // peak RSS (CPU) or peak reserved (CUDA)
};

// The measurements the model is calibrated on (the table above), for README and tests.
const std::vector<MeasuredPeak>& measuredPeaks();

}  // namespace carve::stream
