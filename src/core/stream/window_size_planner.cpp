#include "carve_ros/core/stream/window_size_planner.h"

#include <dlfcn.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <sstream>

#include "carve_ros/core/common/error.h"
#include "carve_ros/core/engine/engine_settings.h"

namespace carve::stream {

namespace {

constexpr double kMb = 1024.0 * 1024.0;
constexpr int kPoseDim = 9;  // absT_quaR_FoV

// Calibration on measuredPeaks() (the header's table): the analytic activations times
// kActivationFactor plus kCpuRuntimeMb cover every measured peak from above (by 1-5 % for
// VGGT-1B). The factor is the measured per-frame slope (530-541 MB per frame for VGGT-1B at
// 518x392, both dtypes; 143 MB for the tiny fixture) over the analytic one (276 and 84 MB):
// glibc's heap, tuned by the tool (engine/cpu_runtime.h), keeps freed blocks, so transients
// of different sizes do not reuse each other's memory.
constexpr double kActivationFactor = 2.0;
constexpr double kCpuRuntimeMb = 128.0;  // the process and the touched LibTorch pages
// Not measured (no GPU was lent): the CUDA context and cuBLAS/cuDNN workspaces, and the caching
// allocator's rounding on top of the CPU-calibrated activations.
constexpr double kCudaRuntimeMb = 600.0;
constexpr double kCudaFragmentation = 1.1;

double dtypeBytes(const std::string& dtype) { return dtype == "fp32" ? 4.0 : 2.0; }

bool isCuda(const std::string& device) { return device.rfind("cuda", 0) == 0; }

int64_t blockParams(int64_t dim, double mlp_ratio, bool qk_norm, int num_heads) {
  const int64_t hidden = static_cast<int64_t>(static_cast<double>(dim) * mlp_ratio);
  const int64_t head_dim = dim / std::max(num_heads, 1);
  int64_t n = 2 * dim;             // norm1
  n += 3 * dim * dim + 3 * dim;    // qkv
  if (qk_norm) n += 4 * head_dim;  // q_norm, k_norm
  n += dim * dim + dim;            // proj
  n += 2 * dim;                    // norm2
  n += dim * hidden + hidden;      // fc1
  n += hidden * dim + dim;         // fc2
  n += 2 * dim;                    // ls1, ls2
  return n;
}

int64_t dptParams(const engine::DptHeadConfig& c, int64_t dim_in) {
  const int64_t f = c.features;
  const auto& oc = c.out_channels;
  int64_t n = 2 * dim_in;  // norm
  for (int64_t ch : oc) n += dim_in * ch + ch;
  if (oc.size() == 4) {
    n += oc[0] * oc[0] * 16 + oc[0];        // 4x4 transposed convolution
    n += oc[1] * oc[1] * 4 + oc[1];         // 2x2
    n += oc[3] * oc[3] * 9 + oc[3];         // 3x3 stride 2
    for (int64_t ch : oc) n += ch * f * 9;  // layer*_rn, no bias
  }
  const int64_t rcu = 2 * (f * f * 9 + f);
  for (int i = 0; i < 4; ++i) n += rcu * (i != 3 ? 2 : 1) + f * f + f;  // refinenets
  n += f * (f / 2) * 9 + f / 2;                                         // output_conv1
  n += (f / 2) * 32 * 9 + 32 + 32 * c.output_dim + c.output_dim;        // output_conv2
  return n;
}

int64_t backboneParams(const engine::ModelConfig& m) {
  const auto& e = m.encoder;
  const auto& a = m.aggregator;
  const int64_t grid = m.img_size / m.patch_size;
  int64_t n = 3 * m.patch_size * m.patch_size * e.embed_dim + e.embed_dim;  // patch embedding
  n += e.embed_dim * (grid * grid + 1 + 1 + e.num_register_tokens + 1);     // pos, cls, reg, mask
  n += e.depth * blockParams(e.embed_dim, e.mlp_ratio, false, e.num_heads) + 2 * e.embed_dim;
  n += 2 * a.depth * blockParams(a.embed_dim, a.mlp_ratio, a.qk_norm, a.num_heads);
  n += 2 * a.embed_dim * (1 + a.num_register_tokens);  // camera and register tokens
  if (m.carve.enabled) {
    const int64_t d = a.embed_dim;
    n += m.carve.fusion_blocks * (4 * d + 4 * d * d + 4 * d + 1);
  }
  return n;
}

int64_t headParams(const engine::ModelConfig& m) {
  const auto& c = m.camera_head;
  const int64_t dim = c.dim_in;
  int64_t n = c.trunk_depth * blockParams(dim, c.mlp_ratio, false, c.num_heads);
  n += 4 * dim + kPoseDim + kPoseDim * dim + dim + 3 * dim * dim + 3 * dim;
  n += dim * (dim / 2) + dim / 2 + (dim / 2) * kPoseDim + kPoseDim;
  const int64_t dim_in = 2 * m.aggregator.embed_dim;
  return n + dptParams(m.depth_head, dim_in) + dptParams(m.point_head, dim_in);
}

std::string readText(const std::string& path) {
  std::ifstream in(path);
  if (!in) return "";
  std::stringstream buffer;
  buffer << in.rdbuf();
  return buffer.str();
}

std::string mb(double bytes) {
  char text[32];
  std::snprintf(text, sizeof(text), "%.0f MB", bytes / kMb);
  return text;
}

}  // namespace

std::string EngineMemorySpec::validate() const {
  if (const std::string problem = engine::deviceProblem(device); !problem.empty()) return problem;
  if (const std::string problem = engine::dtypeProblem(dtype, device); !problem.empty())
    return problem;
  if (const std::string problem = model.validate(); !problem.empty()) return "model: " + problem;
  const int p = model.patch_size;
  if (input_width < p || input_height < p || input_width % p != 0 || input_height % p != 0) {
    return "network input must be positive multiples of the patch size " + std::to_string(p) +
           ", got " + std::to_string(input_width) + "x" + std::to_string(input_height);
  }
  if (output_width < 0 || output_height < 0 || (output_width == 0) != (output_height == 0)) {
    return "output size must be both 0 (network size) or both positive, got " +
           std::to_string(output_width) + "x" + std::to_string(output_height);
  }
  return "";
}

EngineMemorySpec engineMemorySpec(const EngineSpec& spec, bool original_output) {
  EngineMemorySpec m;
  m.model = spec.config.empty() ? engine::ModelConfig::named("vggt-1b")
                                : engine::ModelConfig::fromFile(spec.config);
  m.dtype = spec.dtype;
  m.device = spec.device;
  m.input_width = m.input_height = kWorstCaseInputSide;
  if (original_output) {
    m.output_width = kAssumedOriginalWidth;
    m.output_height = kAssumedOriginalHeight;
  }
  return m;
}

int64_t parameterCount(const engine::ModelConfig& model) {
  return backboneParams(model) + headParams(model);
}

double MemoryPrediction::peakBytes(int frames) const {
  const double s = std::max(frames, 0);
  const double chunk = std::min(s, static_cast<double>(dpt_chunk_frames));
  const double aggregator = s * aggregator_per_frame;
  const double heads = s * heads_per_frame + chunk * dpt_chunk_per_frame;
  if (weights_loaded) return runtime_bytes + std::max(aggregator, heads);
  return std::max(load_bytes, weights_bytes + runtime_bytes + std::max(aggregator, heads));
}

double MemoryPrediction::bytesPerFrame(int frames) const {
  return peakBytes(frames + 1) - peakBytes(frames);
}

MemoryPrediction predictEngineMemory(const EngineMemorySpec& spec) {
  if (const std::string problem = spec.validate(); !problem.empty())
    throw Error("engine memory: " + problem);
  const engine::ModelConfig& m = spec.model;
  const double b = dtypeBytes(spec.dtype);
  const bool cuda = isCuda(spec.device);
  const int64_t p = m.patch_size;
  const int64_t grid = (spec.input_width / p) * (spec.input_height / p);
  const int64_t scale = m.carve.enabled ? m.carve.highres_scale : 1;
  const double out_px = spec.output_width > 0
                            ? static_cast<double>(spec.output_width) * spec.output_height
                            : static_cast<double>(grid * p * p * scale * scale);
  const double net_px = static_cast<double>(grid * p * p * scale * scale);  // DPT output size
  const double tokens = static_cast<double>(grid + 1 + m.aggregator.num_register_tokens);
  const double enc_tokens =
      static_cast<double>(grid * scale * scale + 1 + m.encoder.num_register_tokens);
  const double c = m.aggregator.embed_dim;
  const double kept = static_cast<double>(m.keptLayers().size());
  const double mlp = m.aggregator.mlp_ratio;

  MemoryPrediction out;
  const double backbone = static_cast<double>(backboneParams(m));
  const double heads = static_cast<double>(headParams(m));
  out.runtime_bytes = (cuda ? kCudaRuntimeMb : kCpuRuntimeMb) * kMb;
  // The weights are built in fp32 (and moved to the GPU in fp32) before the backbone is
  // converted. On CUDA the caching allocator hands the freed fp32 blocks to the activations; on
  // the CPU glibc keeps them in the heap: measured, bf16 peaks only 100-150 MB below fp32, so
  // the CPU counts fp32 weights whatever the dtype.
  out.load_bytes = 4.0 * (backbone + heads) + out.runtime_bytes;
  out.weights_bytes = cuda ? b * backbone + 4.0 * heads : 4.0 * (backbone + heads);
  out.weights_loaded = spec.weights_loaded;

  // Aggregator: kept layers (dtype), the block's transient (x, norm, qkv, q/k copies, MLP hidden
  // and GELU), the frame output held for the concatenation, the encoder's output.
  const double block_transient = (8.0 + 2.0 * mlp) * tokens * c * b;
  const double encoder_transient =
      (8.0 + 2.0 * m.encoder.mlp_ratio) * enc_tokens * m.encoder.embed_dim * b;
  out.aggregator_per_frame = kActivationFactor * (kept * tokens * 2.0 * c * b + c * tokens * b +
                                                  std::max(block_transient, encoder_transient));
  // Heads: kept layers in fp32, depth/conf and points/conf (6 floats per output pixel, twice:
  // the network's and the published ones), the input image.
  out.heads_per_frame = kActivationFactor * (kept * tokens * 2.0 * c * 4.0 +
                                             6.0 * 4.0 * (net_px + out_px) + 3.0 * 4.0 * net_px);
  // One DPT chunk: the four projected maps, their 'features'-channel versions, the refinenet
  // outputs up to 8x the grid, output_conv1 (features/2) before and after the resize to the
  // output size, output_conv2's 32 channels.
  const auto& d = m.depth_head;
  const double f = d.features;
  const double g = static_cast<double>(grid);  // the heads read the low-resolution grid
  double maps = 0.0;
  if (d.out_channels.size() == 4) {
    maps = g * (16.0 * d.out_channels[0] + 4.0 * d.out_channels[1] + d.out_channels[2] +
                0.25 * d.out_channels[3]);
  }
  maps += g * f * (16.0 + 4.0 + 1.0 + 0.25);
  const double refine = g * f * (64.0 + 16.0);          // refinenet[0] output and its input
  const double conv1 = g * (f / 2.0) * 64.0;            // output_conv1 at 8x the grid
  const double full = net_px * (f / 2.0 + 2.0 * 32.0);  // resized conv1, conv2's 32 channels
  out.dpt_chunk_per_frame =
      kActivationFactor * 4.0 * (maps + std::max(refine + conv1, conv1 + full));
  out.dpt_chunk_frames = 8;

  if (cuda) {
    out.aggregator_per_frame *= kCudaFragmentation;
    out.heads_per_frame *= kCudaFragmentation;
    out.dpt_chunk_per_frame *= kCudaFragmentation;
  }
  return out;
}

std::string WindowSizePlannerConfig::validate() const {
  if (overlap < 1) return "window_overlap must be >= 1, got " + std::to_string(overlap);
  if (max_window < minWindow()) {
    return "max window " + std::to_string(max_window) + " is below the smallest window " +
           std::to_string(minWindow()) + " (window_overlap + 2)";
  }
  if (!(safety_fraction >= 0.0 && safety_fraction < 1.0))
    return "safety fraction must be in [0, 1), got " + std::to_string(safety_fraction);
  if (!(reserve_mb >= 0.0)) return "reserve must be >= 0 MB, got " + std::to_string(reserve_mb);
  return "";
}

WindowSizePlan planWindowSize(const EngineMemorySpec& spec, double free_bytes,
                              const WindowSizePlannerConfig& config) {
  if (const std::string problem = config.validate(); !problem.empty())
    throw Error("window_size auto: " + problem);
  const MemoryPrediction prediction = predictEngineMemory(spec);
  WindowSizePlan plan;
  plan.free_bytes = std::max(free_bytes, 0.0);
  plan.budget_bytes =
      std::max(0.0, plan.free_bytes * (1.0 - config.safety_fraction) - config.reserve_mb * kMb);
  const int smallest = config.minWindow();
  const double smallest_bytes = prediction.peakBytes(smallest);
  if (smallest_bytes > plan.budget_bytes) {
    std::ostringstream why;
    why << "window_size auto: not even the smallest window of " << smallest
        << " frames (window_overlap " << config.overlap << " + 2) fits on " << spec.device
        << ": it needs " << mb(smallest_bytes) << " (" << spec.dtype << ", " << spec.input_width
        << "x" << spec.input_height << " input";
    if (!spec.weights_loaded) why << ", weights " << mb(prediction.weights_bytes);
    why << "), " << mb(plan.free_bytes) << " is free and " << mb(plan.budget_bytes)
        << " usable after the safety margin; free memory, use dtype bf16"
        << (isCuda(spec.device) ? " or fp16" : "") << ", or lower window_overlap";
    throw Error(why.str());
  }
  // peakBytes is non-decreasing in frames: the last window that fits is the answer.
  plan.window_size = smallest;
  for (int s = smallest + 1; s <= config.max_window; ++s) {
    if (prediction.peakBytes(s) > plan.budget_bytes) break;
    plan.window_size = s;
  }
  plan.predicted_bytes = prediction.peakBytes(plan.window_size);
  std::ostringstream why;
  why << "window_size auto = " << plan.window_size << " on " << spec.device << " (" << spec.dtype
      << ", " << spec.input_width << "x" << spec.input_height << " input): predicted peak "
      << mb(plan.predicted_bytes) << " of " << mb(plan.budget_bytes) << " usable ("
      << mb(plan.free_bytes) << " free less " << config.safety_fraction * 100.0 << "% and "
      << config.reserve_mb << " MB)";
  if (!spec.weights_loaded) why << ", weights " << mb(prediction.weights_bytes);
  why << ", " << mb(prediction.bytesPerFrame(plan.window_size)) << " per further frame; ";
  if (plan.window_size == config.max_window) {
    why << "capped at the maximum " << config.max_window;
  } else {
    why << plan.window_size + 1 << " frames would need "
        << mb(prediction.peakBytes(plan.window_size + 1));
  }
  plan.reason = why.str();
  return plan;
}

std::optional<double> parseMemAvailable(const std::string& meminfo) {
  std::istringstream lines(meminfo);
  std::string line;
  while (std::getline(lines, line)) {
    if (line.rfind("MemAvailable:", 0) != 0) continue;
    std::istringstream fields(line.substr(13));
    double value = 0.0;
    std::string unit;
    if (!(fields >> value) || value < 0.0) return std::nullopt;
    fields >> unit;
    if (unit.empty() || unit == "B") return value;
    if (unit == "kB") return value * 1024.0;
    return std::nullopt;
  }
  return std::nullopt;
}

std::optional<double> cgroupHeadroom(const std::string& limit_text, const std::string& usage_text) {
  std::istringstream limit_in(limit_text), usage_in(usage_text);
  double limit = 0.0, usage = 0.0;
  if (!(limit_in >> limit)) return std::nullopt;  // "max" or empty: no limit
  // cgroup v1 writes a huge number (close to 2^63) for "no limit".
  if (limit <= 0.0 || limit >= 9.0e18) return std::nullopt;
  if (!(usage_in >> usage)) usage = 0.0;
  return std::max(0.0, limit - usage);
}

FreeMemory freeCpuMemory() {
  const std::string meminfo = readText("/proc/meminfo");
  const std::optional<double> available = parseMemAvailable(meminfo);
  if (!available) {
    throw Error(
        "window_size auto: cannot read MemAvailable from /proc/meminfo; set window_size to a "
        "number");
  }
  FreeMemory free{*available, "MemAvailable"};
  struct Cgroup {
    const char* limit;
    const char* usage;
    const char* name;
  };
  const Cgroup cgroups[] = {
      {"/sys/fs/cgroup/memory.max", "/sys/fs/cgroup/memory.current", "cgroup memory.max"},
      {"/sys/fs/cgroup/memory/memory.limit_in_bytes", "/sys/fs/cgroup/memory/memory.usage_in_bytes",
       "cgroup memory.limit_in_bytes"}};
  for (const Cgroup& cgroup : cgroups) {
    const std::optional<double> headroom =
        cgroupHeadroom(readText(cgroup.limit), readText(cgroup.usage));
    if (headroom && *headroom < free.bytes) free = {*headroom, cgroup.name};
  }
  return free;
}

FreeMemory freeCudaMemory(const std::string& device) {
  if (const std::string problem = engine::deviceProblem(device); !problem.empty())
    throw Error("window_size auto: " + problem);
  const int index = device == "cuda" ? 0 : std::stoi(device.substr(5));
  const std::string fix = "; set window_size to a number";
  void* cudart = nullptr;
  for (const char* name : {"libcudart.so", "libcudart.so.12", "libcudart.so.11.0"}) {
    cudart = dlopen(name, RTLD_NOW | RTLD_LOCAL);
    if (cudart) break;
  }
  if (!cudart) {
    throw Error("window_size auto on " + device +
                ": cannot read the free GPU memory: the CUDA runtime (libcudart.so) is not "
                "installed or not on the library path" +
                fix);
  }
  using SetDevice = int (*)(int);
  using MemGetInfo = int (*)(std::size_t*, std::size_t*);
  const auto set_device = reinterpret_cast<SetDevice>(dlsym(cudart, "cudaSetDevice"));
  const auto mem_get_info = reinterpret_cast<MemGetInfo>(dlsym(cudart, "cudaMemGetInfo"));
  if (!set_device || !mem_get_info) {
    throw Error("window_size auto on " + device +
                ": libcudart has no cudaSetDevice/cudaMemGetInfo" + fix);
  }
  std::size_t free_bytes = 0, total_bytes = 0;
  if (const int status = set_device(index); status != 0) {
    throw Error("window_size auto on " + device + ": cudaSetDevice(" + std::to_string(index) +
                ") failed with CUDA error " + std::to_string(status) +
                " (no such GPU, or no driver)" + fix);
  }
  if (const int status = mem_get_info(&free_bytes, &total_bytes); status != 0) {
    throw Error("window_size auto on " + device + ": cudaMemGetInfo failed with CUDA error " +
                std::to_string(status) + fix);
  }
  // The library stays loaded: LibTorch shares the process's CUDA context.
  return {static_cast<double>(free_bytes),
          "cudaMemGetInfo on " + device + " (of " + mb(static_cast<double>(total_bytes)) + ")"};
}

FreeMemory freeDeviceMemory(const std::string& device) {
  return isCuda(device) ? freeCudaMemory(device) : freeCpuMemory();
}

WindowSizePlan planWindowSizeForDevice(const EngineMemorySpec& spec,
                                       const WindowSizePlannerConfig& config) {
  if (const std::string problem = spec.validate(); !problem.empty())
    throw Error("window_size auto: " + problem);
  const FreeMemory free = freeDeviceMemory(spec.device);
  WindowSizePlan plan = planWindowSize(spec, free.bytes, config);
  plan.reason += " [free memory: " + free.source + "]";
  return plan;
}

const std::vector<MeasuredPeak>& measuredPeaks() {
  static const std::vector<MeasuredPeak> table = {
      // carve_bench_engine --perturb --repeats 1 --warmup 0, 2 threads (tiny: 1), peak RSS MiB.
      {"vggt-1b", "fp32", "cpu", 2, 518, 392, 5689.2},
      {"vggt-1b", "fp32", "cpu", 4, 518, 392, 6749.4},
      {"vggt-1b", "bf16", "cpu", 2, 518, 392, 5533.8},
      {"vggt-1b", "bf16", "cpu", 4, 518, 392, 6615.0},
      {"tiny", "fp32", "cpu", 2, 518, 392, 371.4},
      {"tiny", "fp32", "cpu", 8, 518, 392, 1227.3},
  };
  return table;
}

}  // namespace carve::stream
