// carve_bench_engine: times one window through the network. Human lines on stderr; the last
// stdout line is one JSON object. Weights: the model's initial values, a checkpoint (--weights),
// or --perturb: the initial values perturbed as ../shared/tools/make_full_case.py perturbs the
// reference's (small Gaussian noise, norm weights near 1, LayerScale gammas near 0.3, tokens
// N(0, 0.5^2)), so that no path sits at a trivial value. Timings on the CPU depend on the values
// (the reference runs 3x slower on default-initialised weights): compare runs on --perturb or
// real weights. Needs LibTorch only (no OpenCV), so the LibTorch-only build has it too.
//
//   carve_bench_engine (--config C | --arch vggt-1b|carve-1b) --frames S --size WxH
//                      [--dtype fp32|bf16|fp16] [--threads N] [--repeats R] [--warmup K]
//                      [--device cpu|cuda|cuda:N] [--weights W.safetensors | --perturb [--seed N]]
//                      [--point-head on|off|both] [--profile] [--inputs I.safetensors]
//                      [--roof N]
//
// --inputs takes the images [S,3,H,W] from a case's inputs.safetensors (make_full_case.py), so
// that the reference and the engine are timed on the same input; --frames/--size then follow
// it. Without it the input is uniform noise of --frames and --size.
//
// --point-head both times forwards with and without the point head (RunnerConfig::point_head)
// in the same run, alternating, so that both see the same machine; --profile then also splits the
// time of each part (aggregator, camera head, depth head, point head) by ATen op class (GEMM,
// attention, convolution, softmax, norm, GELU, copies, element-wise, resize) in wall and CPU time
// from RecordFunction callbacks on the main thread.
//
// --roof N times, after the forwards, an NxN by NxN product in the run's dtype on the same device
// and threads, through the GEMM the engine's linear layers use (default 4096 on the CPU, 8192 on
// CUDA; 0 skips it), and reports the engine's achieved GFLOP/s as a fraction of that GEMM roof
// (JSON: roof_n, roof_gemm, roof_gflops, roof_fraction; on the CPU also roof_cpu_fraction, the
// same ratio per CPU second, which a shared machine disturbs less).

#include <sys/resource.h>

#include <algorithm>
#include <array>
#include <chrono>
#include <cstdio>
#include <ctime>
#include <fstream>
#include <iostream>
#include <map>
#include <memory>
#include <sstream>
#include <string>
#include <vector>

#include <ATen/ATen.h>
#include <ATen/Parallel.h>
#include <ATen/record_function.h>
#include <c10/core/InferenceMode.h>
#include <torch/cuda.h>
#include <torch/version.h>
#include <nlohmann/json.hpp>
#ifdef CARVE_CUDA_MEMORY_STATS  // engine_net.cmake: this LibTorch has CUDA and these link
#include <c10/cuda/CUDACachingAllocator.h>
#include <c10/cuda/CUDAFunctions.h>
#endif

#include "carve_ros/core/common/error.h"
#include "carve_ros/core/engine/cancel_token.h"
#include "carve_ros/core/engine/cpu_gemm.h"
#include "carve_ros/core/engine/cpu_runtime.h"
#include "carve_ros/core/engine/engine_settings.h"
#include "carve_ros/core/engine/flop_count.h"
#include "carve_ros/core/engine/safetensors.h"
#include "carve_ros/core/engine/vggt.h"
#include "carve_ros/core/engine/weights.h"

namespace {

using carve::Error;
using namespace carve::engine;
using Clock = std::chrono::steady_clock;

struct Args {
  std::string config_path, arch = "vggt-1b", dtype = "fp32", device = "cpu", weights, inputs;
  int frames = 2, width = 518, height = 392, threads = 2, repeats = 3, warmup = 1, seed = 11;
  int roof = -1;  // -1: by device (kRoofCpu, kRoofCuda)
  bool profile = false, perturb = false;
  std::string point_head = "on";  // on | off | both
};

void usage() {
  std::cerr
      << "usage: carve_bench_engine (--config C | --arch vggt-1b|carve-1b) --frames S --size WxH\n"
         "         [--dtype fp32|bf16|fp16] [--threads N] [--repeats R] [--warmup K]\n"
         "         [--device cpu|cuda|cuda:N] [--weights W.safetensors | --perturb [--seed N]]\n"
         "         [--point-head on|off|both] [--profile] [--inputs I.safetensors]\n"
         "         [--roof N]  (GEMM roof size; default 4096 on the CPU, 8192 on CUDA; 0 skips)\n";
}

int toInt(const std::string& flag, const std::string& value) {
  try {
    size_t used = 0;
    const int v = std::stoi(value, &used);
    if (used == value.size()) return v;
  } catch (const std::exception&) {
  }
  throw Error(flag + ": expected an integer, got '" + value + "'");
}

Args parse(int argc, char** argv) {
  Args a;
  for (int i = 1; i < argc; ++i) {
    const std::string flag = argv[i];
    auto next = [&]() -> std::string {
      if (i + 1 >= argc) throw Error(flag + ": missing value");
      return argv[++i];
    };
    if (flag == "--config") {
      a.config_path = next();
    } else if (flag == "--arch") {
      a.arch = next();
    } else if (flag == "--frames") {
      a.frames = toInt(flag, next());
    } else if (flag == "--size") {
      const std::string v = next();
      const auto x = v.find('x');
      if (x == std::string::npos) throw Error("--size: expected WxH, got '" + v + "'");
      a.width = toInt(flag, v.substr(0, x));
      a.height = toInt(flag, v.substr(x + 1));
    } else if (flag == "--dtype") {
      a.dtype = next();
    } else if (flag == "--threads") {
      a.threads = toInt(flag, next());
    } else if (flag == "--repeats") {
      a.repeats = toInt(flag, next());
    } else if (flag == "--warmup") {
      a.warmup = toInt(flag, next());
    } else if (flag == "--device") {
      a.device = next();
    } else if (flag == "--weights") {
      a.weights = next();
    } else if (flag == "--inputs") {
      a.inputs = next();
    } else if (flag == "--perturb") {
      a.perturb = true;
    } else if (flag == "--seed") {
      a.seed = toInt(flag, next());
    } else if (flag == "--point-head") {
      a.point_head = next();
      if (a.point_head != "on" && a.point_head != "off" && a.point_head != "both") {
        throw Error("--point-head: expected on, off or both, got '" + a.point_head + "'");
      }
    } else if (flag == "--profile") {
      a.profile = true;
    } else if (flag == "--roof") {
      a.roof = toInt(flag, next());
      if (a.roof < 0) {
        throw Error("--roof: expected a size >= 0 (0 skips the roof), got " +
                    std::to_string(a.roof));
      }
    } else if (flag == "--help" || flag == "-h") {
      usage();
      std::exit(0);
    } else {
      throw Error("unknown argument '" + flag + "'");
    }
  }
  if (a.frames < 1 || a.repeats < 1 || a.warmup < 0 || a.threads < 0) {
    throw Error("--frames and --repeats must be >= 1, --warmup and --threads >= 0");
  }
  if (const std::string problem = deviceProblem(a.device); !problem.empty()) {
    throw Error("--" + problem);
  }
  if (a.perturb && !a.weights.empty()) throw Error("give --weights or --perturb, not both");
  return a;
}

// The recipe of ../shared/tools/make_full_case.py, applied to our parameters (their names are the
// reference's): tokens N(0, 0.5^2), 1-D norm weights 1 + N(0, 0.1^2), LayerScale gammas
// 0.3 + N(0, 0.1^2), everything else + N(0, 0.02^2); the camera head's FoV biases 1 (a positive
// FoV). Runs on the parameters' device (fast on a GPU); the same seed gives the same weights on
// the same device.
void perturbLikeTheReferenceCase(torch::nn::Module& model, int seed) {
  at::NoGradGuard no_grad;
  at::manual_seed(seed);
  const auto endsWith = [](const std::string& s, const std::string& tail) {
    return s.size() >= tail.size() && s.compare(s.size() - tail.size(), tail.size(), tail) == 0;
  };
  for (const auto& item : model.named_parameters()) {
    const std::string& name = item.key();
    at::Tensor p = item.value();
    if (endsWith(name, "mask_token")) continue;
    const at::Tensor noise = at::randn(p.sizes(), p.options());
    if (name.find("token") != std::string::npos) {
      p.copy_(noise * 0.5);
    } else if (p.dim() == 1 && name.find("norm") != std::string::npos && endsWith(name, "weight")) {
      p.copy_(noise * 0.1 + 1.0);
    } else if (endsWith(name, ".gamma")) {
      p.copy_(noise * 0.1 + 0.3);
    } else {
      p.add_(noise * 0.02);
    }
  }
  auto params = model.named_parameters();
  if (at::Tensor* fov_bias = params.find("camera_head.pose_branch.fc2.bias")) {
    fov_bias->narrow(0, 7, 2).fill_(1.0);
  }
}

// Peak GPU memory of the caching allocator since the last reset, in MB: {allocated, reserved};
// {-1, -1} where this build cannot tell (CPU, or a LibTorch whose statistics do not build).
struct GpuMemory {
  double allocated_mb = -1.0;
  double reserved_mb = -1.0;
};

#ifdef CARVE_CUDA_MEMORY_STATS
c10::DeviceIndex cudaIndex(const at::Device& device) {
  return device.has_index() ? device.index() : c10::cuda::current_device();
}
void resetGpuPeak(const at::Device& device) {
  if (device.is_cuda()) c10::cuda::CUDACachingAllocator::resetPeakStats(cudaIndex(device));
}
GpuMemory gpuPeak(const at::Device& device) {
  if (!device.is_cuda()) return {};
  const auto stats = c10::cuda::CUDACachingAllocator::getDeviceStats(cudaIndex(device));
  return {stats.allocated_bytes[0].peak / 1e6, stats.reserved_bytes[0].peak / 1e6};
}
#else
void resetGpuPeak(const at::Device&) {}
GpuMemory gpuPeak(const at::Device&) { return {}; }
#endif

nlohmann::json orNull(double v) { return v < 0.0 ? nlohmann::json() : nlohmann::json(v); }

double peakRssMb() {
  // VmHWM is the resident high-water mark; getrusage is the fallback.
  std::ifstream status("/proc/self/status");
  std::string line;
  while (std::getline(status, line)) {
    if (line.rfind("VmHWM:", 0) == 0) {
      std::istringstream in(line.substr(6));
      double kb = 0;
      in >> kb;
      return kb / 1024.0;
    }
  }
  rusage usage{};
  getrusage(RUSAGE_SELF, &usage);
  return static_cast<double>(usage.ru_maxrss) / 1024.0;
}

double msSince(Clock::time_point start) {
  return std::chrono::duration<double, std::milli>(Clock::now() - start).count();
}

double cpuMs(clockid_t clock) {
  timespec ts{};
  clock_gettime(clock, &ts);
  return static_cast<double>(ts.tv_sec) * 1e3 + static_cast<double>(ts.tv_nsec) * 1e-6;
}
double processCpuMs() { return cpuMs(CLOCK_PROCESS_CPUTIME_ID); }
double threadCpuMs() { return cpuMs(CLOCK_THREAD_CPUTIME_ID); }

void synchronize(const at::Device& device) {
  if (device.is_cuda())
    at::empty({1}, at::TensorOptions().device(device)).cpu();  // waits for the stream
}

// How quickly a forward can be abandoned (CancelToken): the longest stretch of work between two
// check points of one forward, from its start to its end. On CUDA the checks only see kernel
// launches, so this bounds the CPU side only.
struct CancelGaps {
  Clock::time_point last;
  std::string last_stage = "start";
  double max_ms = 0.0;
  std::string max_after;  // the check point the longest stretch began at
  int checks = 0;

  void reset() {
    *this = CancelGaps();
    last = Clock::now();
  }
  void note(const std::string& stage) {
    const auto now = Clock::now();
    const double ms = std::chrono::duration<double, std::milli>(now - last).count();
    if (ms > max_ms) {
      max_ms = ms;
      max_after = last_stage;
    }
    last = now;
    last_stage = stage;
  }
};

// The op-class profile: the main thread's outermost ATen ops, timed by RecordFunction callbacks
// registered for this thread only (LibTorch's intra-op workers run kernels, not ops). An op's
// time includes the ops it calls; what lies between ops (module code, views, the callbacks'
// own cost) is reported as "between ops". Each op gets its wall time and the process's CPU time
// (all threads): on a shared machine the wall shares stretch with the load, the CPU shares do
// not (LibTorch's OpenMP workers then wait passively, OMP_WAIT_POLICY=PASSIVE as scripts/carve
// sets it, so an idle worker costs no CPU).
struct OpTime {
  double wall_ms = 0.0, cpu_ms = 0.0;
};
thread_local int t_op_depth = 0;
thread_local std::map<std::string, OpTime>* t_op_times = nullptr;  // by op name

struct OpStart : at::ObserverContext {
  Clock::time_point start = Clock::now();
  double cpu_start = processCpuMs();
  bool outermost = false;
};

std::unique_ptr<at::ObserverContext> onOpStart(const at::RecordFunction&) {
  auto op = std::make_unique<OpStart>();
  op->outermost = t_op_depth++ == 0;
  return op;
}

void onOpEnd(const at::RecordFunction& fn, at::ObserverContext* ctx) {
  --t_op_depth;
  const auto* op = static_cast<const OpStart*>(ctx);
  if (op->outermost && t_op_times != nullptr) {
    OpTime& t = (*t_op_times)[fn.name()];
    t.wall_ms += msSince(op->start);
    t.cpu_ms += processCpuMs() - op->cpu_start;
  }
}

constexpr std::array<const char*, 10> kOpClasses = {
    "GEMM", "attention", "convolution",  "softmax", "norm",
    "GELU", "copies",    "element-wise", "resize",  "between ops"};

// "attention" is the engine's fused CPU attention (carve::attention: its products, softmax
// and layout in one); "copies" are layout changes and dtype conversions.
const char* opClass(const std::string& op) {
  const auto has = [&op](const char* part) { return op.find(part) != std::string::npos; };
  if (has("carve::attention")) return "attention";
  if (has("linear") || has("addmm") || has("::mm") || has("bmm") || has("matmul")) return "GEMM";
  if (has("conv")) return "convolution";
  if (has("softmax")) return "softmax";
  if (has("norm")) return "norm";  // layer/group/batch norm and vector norms
  if (has("gelu")) return "GELU";
  if (has("upsample") || has("interpolate") || has("grid_sampler")) return "resize";
  if (has("copy") || has("contiguous") || has("clone") || has("::cat") || has("::stack") ||
      has("::to") || has("reshape")) {
    return "copies";
  }
  return "element-wise";
}

struct PartProfile {
  std::string part;
  double ms = 0.0, cpu_ms = 0.0;
  std::map<std::string, double> class_ms, class_cpu_ms;  // kOpClasses
  std::map<std::string, OpTime> by_op;
};

// Runs `fn` once with the op callbacks on and splits its wall and CPU time by op class.
template <typename Fn>
PartProfile profilePart(const std::string& part, const at::Device& device, Fn&& fn) {
  std::map<std::string, OpTime> by_op;
  t_op_times = &by_op;
  const at::CallbackHandle handle = at::addThreadLocalCallback(
      at::RecordFunctionCallback(onOpStart, onOpEnd).scopes({at::RecordScope::FUNCTION}));
  const auto start = Clock::now();
  const double cpu_start = processCpuMs();
  fn();
  synchronize(device);
  PartProfile profile{part, msSince(start), processCpuMs() - cpu_start, {}, {}, {}};
  at::removeCallback(handle);
  t_op_times = nullptr;
  OpTime in_ops;
  for (const char* c : kOpClasses) profile.class_ms[c] = profile.class_cpu_ms[c] = 0.0;
  for (const auto& [op, t] : by_op) {
    profile.class_ms[opClass(op)] += t.wall_ms;
    profile.class_cpu_ms[opClass(op)] += t.cpu_ms;
    in_ops.wall_ms += t.wall_ms;
    in_ops.cpu_ms += t.cpu_ms;
  }
  profile.class_ms["between ops"] = std::max(0.0, profile.ms - in_ops.wall_ms);
  profile.class_cpu_ms["between ops"] = std::max(0.0, profile.cpu_ms - in_ops.cpu_ms);
  profile.by_op = std::move(by_op);
  return profile;
}

double median(std::vector<double> values) {
  std::sort(values.begin(), values.end());
  return values.empty() ? 0.0 : values[values.size() / 2];
}

// The GEMM roof: what one large square product reaches in the run's dtype, on the same device and
// threads as the forwards (run()'s CpuThreadsScope covers it), through the GEMM the engine's
// linear layers use there, so that the engine's achieved GFLOP/s reads as a share of what this
// machine's GEMMs give it. On the CPU: oneDNN's GEMMs (cpuGemm, carve::engine::linear), not
// at::mm, whose fp32 OpenBLAS is half as fast per core here (measured at 4096: 110 against 220
// GFLOP per CPU second, the whole vggt-1b fp32 forward 160) and whose bf16 matmul is ~15 % slower
// than dnnl_gemm_bf16bf16f32 (767 against ~880 GFLOP/s): neither would be a roof. On CUDA
// at::mm, which is what at::linear runs (cuBLAS). Median of a few reps after warmups that page in
// the operands and start the thread pools.
constexpr int64_t kRoofCpu = 4096, kRoofCuda = 8192;
constexpr int kRoofWarmup = 2, kRoofRepeats = 3;

struct GemmRoof {
  int64_t n = 0;  // 0: not measured, and the rest -1 (null in the JSON)
  double ms = -1.0, cpu_ms = -1.0, gflops = -1.0;
  std::string gemm;  // which product was timed
};

GemmRoof measureGemmRoof(int64_t n, at::ScalarType dtype, const at::Device& device) {
  c10::InferenceMode guard;
  at::manual_seed(1);
  const auto options = at::TensorOptions().dtype(dtype).device(device);
  const at::Tensor a = at::randn({n, n}, options), b = at::randn({n, n}, options);
  const bool onednn =
      device.is_cpu() && cpuGemmAvailable() && (dtype == at::kFloat || dtype == at::kBFloat16);
  // Reused: the reps time the product, not malloc. oneDNN's bf16 GEMM writes float32.
  at::Tensor c = at::empty({n, n}, onednn ? options.dtype(at::kFloat) : options);
  std::vector<double> ms, cpu_ms;
  for (int i = 0; i < kRoofWarmup + kRoofRepeats; ++i) {
    synchronize(device);  // CUDA: start the clock on an idle stream
    const auto start = Clock::now();
    const double cpu_start = processCpuMs();
    if (onednn && dtype == at::kFloat) {
      cpuGemm(/*trans_b=*/false, n, n, n, 1.0F, a.data_ptr<float>(), n, b.data_ptr<float>(), n,
              0.0F, c.data_ptr<float>(), n);
    } else if (onednn) {
      cpuGemm(/*trans_b=*/false, n, n, n, 1.0F, a.data_ptr<c10::BFloat16>(), n,
              b.data_ptr<c10::BFloat16>(), n, 0.0F, c.data_ptr<float>(), n);
    } else {
      at::mm_out(c, a, b);
    }
    synchronize(device);
    if (i >= kRoofWarmup) {
      ms.push_back(msSince(start));
      cpu_ms.push_back(processCpuMs() - cpu_start);
    }
  }
  const double gflop = 2.0 * static_cast<double>(n) * static_cast<double>(n * n) * 1e-9;
  return {n, median(ms), median(cpu_ms), gflop / (median(ms) / 1000.0),
          !onednn               ? "at::mm"
          : dtype == at::kFloat ? "dnnl_sgemm"
                                : "dnnl_gemm_bf16bf16f32"};
}

int run(Args args) {
  const ModelConfig config = args.config_path.empty() ? ModelConfig::named(args.arch)
                                                      : ModelConfig::fromFile(args.config_path);
  const std::string arch = args.config_path.empty() ? args.arch : args.config_path;
  if (args.width % config.patch_size != 0 || args.height % config.patch_size != 0) {
    throw Error("--size " + std::to_string(args.width) + "x" + std::to_string(args.height) +
                " must be a multiple of the patch size " + std::to_string(config.patch_size));
  }
  const torch::ScalarType dtype = parseBackboneDtype(args.dtype);
  configureCpuRuntime(args.threads, /*tune_allocator=*/true);  // the tool owns its process
  // The forwards' thread count as the engine gets it (cpu_runtime.h), on this thread: the
  // same count as above here, but what a runner inside a shared process does.
  const CpuThreadsScope forward_threads(args.threads);
  if (args.device != "cpu" && !torch::cuda::is_available()) {
    throw Error("--device " + args.device +
                ": CUDA is not available (this LibTorch has no CUDA or no GPU is visible)");
  }
  const at::Device device(args.device);

  std::fprintf(stderr, "building %s (%d threads)...\n", arch.c_str(), at::get_num_threads());
  auto t0 = Clock::now();
  Vggt model(config);
  if (!args.weights.empty()) {
    const SafetensorsFile file = SafetensorsFile::open(args.weights);
    std::fprintf(stderr, "%s\n", loadWeights(*model, file).summary().c_str());
  }
  model->to(device);
  if (args.perturb) perturbLikeTheReferenceCase(*model, args.seed);
  model->setBackboneDtype(dtype);
  model->eval();
  int64_t params = 0;
  for (const auto& p : model->parameters()) params += p.numel();
  std::fprintf(stderr, "model ready in %.1f s: %.3f B parameters, %s weights\n",
               msSince(t0) / 1000.0, params * 1e-9,
               args.perturb ? "perturbed random" : (args.weights.empty() ? "initial" : "loaded"));

  CancelToken cancel;  // never cancelled: its hook measures the stretches between check points
  CancelGaps gaps;
  cancel.setHook([&gaps](const char* stage, int index) {
    ++gaps.checks;
    gaps.note(index >= 0 ? std::string(stage) + " " + std::to_string(index) : stage);
  });
  model->setCancelToken(&cancel);

  at::manual_seed(0);
  at::Tensor images = at::rand({args.frames, 3, args.height, args.width});
  if (!args.inputs.empty()) {
    const SafetensorsFile file = SafetensorsFile::open(args.inputs);
    images = toTensor(file.tensor("images")).to(at::kFloat).clone();
    if (images.dim() != 4 || images.size(1) != 3) {
      throw Error("--inputs " + args.inputs + ": expected images [S,3,H,W], got " +
                  std::string(c10::str(images.sizes())));
    }
    args.frames = static_cast<int>(images.size(0));
    args.height = static_cast<int>(images.size(2));
    args.width = static_cast<int>(images.size(3));
  }
  images = images.to(device);
  synchronize(device);
  resetGpuPeak(device);  // the forwards' peak: weights and input included, loading excluded
  // Wall and process CPU time (robust to a shared machine), with the point head [1] and
  // without [0]. --point-head both alternates the order within each iteration.
  std::array<std::vector<double>, 2> times, cpu_times;
  std::vector<bool> modes;
  if (args.point_head != "off") modes.push_back(true);
  if (args.point_head != "on") modes.push_back(false);
  int64_t out_h = 0, out_w = 0;
  for (int i = 0; i < args.warmup + args.repeats; ++i) {
    for (std::size_t m = 0; m < modes.size(); ++m) {
      const bool point_head = modes[(m + i) % modes.size()];
      model->setPointHeadEnabled(point_head);
      const auto start = Clock::now();
      const double cpu_start = processCpuMs(), main_cpu_start = threadCpuMs();
      gaps.reset();
      const VggtOutput out = model->forward(images);
      synchronize(device);
      gaps.note("end");
      const double ms = msSince(start);
      const double cpu_ms = processCpuMs() - cpu_start;
      // The main thread's share tells a forward that ran on one core from a busy machine.
      const double main_cpu_ms = threadCpuMs() - main_cpu_start;
      out_h = out.depth.size(1);
      out_w = out.depth.size(2);
      const bool warm = i < args.warmup;
      std::fprintf(stderr,
                   "%s %d (point head %s): %.1f ms wall, %.1f ms CPU (%.1f ms on the main "
                   "thread)\n",
                   warm ? "warmup" : "run", warm ? i : i - args.warmup, point_head ? "on" : "off",
                   ms, cpu_ms, main_cpu_ms);
      if (!warm) {
        times[point_head].push_back(ms);
        cpu_times[point_head].push_back(cpu_ms);
      }
    }
  }
  model->setCancelToken(nullptr);
  model->setPointHeadEnabled(true);
  std::vector<PartProfile> parts;
  if (args.profile) {
    c10::InferenceMode guard;
    AggregatorOutput tokens;
    parts.push_back(profilePart("aggregator", device, [&] {
      tokens = model->aggregator->forward(images);
      for (auto& layer : tokens.layers) layer = layer.to(at::kFloat);
    }));
    parts.push_back(profilePart("camera head", device, [&] {
      model->camera_head->forward(tokens.layer(config.aggregator.depth - 1));
    }));
    parts.push_back(profilePart("depth head", device, [&] {
      model->depth_head->forward(tokens, args.height, args.width, out_h, out_w);
    }));
    parts.push_back(profilePart("point head", device, [&] {
      model->point_head->forward(tokens, args.height, args.width, out_h, out_w);
    }));
    PartProfile all{"forward", 0.0, 0.0, {}, {}, {}};
    for (const PartProfile& p : parts) {
      all.ms += p.ms;
      all.cpu_ms += p.cpu_ms;
      for (const auto& [c, ms] : p.class_ms) all.class_ms[c] += ms;
      for (const auto& [c, ms] : p.class_cpu_ms) all.class_cpu_ms[c] += ms;
    }
    parts.push_back(all);
    std::fprintf(
        stderr, "profile (one forward with op callbacks; shares of the part's wall / CPU time):\n");
    for (const PartProfile& p : parts) {
      std::string line;
      char buf[96];
      for (const char* c : kOpClasses) {
        std::snprintf(buf, sizeof(buf), "%s%s %.1f/%.1f%%", line.empty() ? "" : ", ", c,
                      100.0 * p.class_ms.at(c) / std::max(p.ms, 1e-9),
                      100.0 * p.class_cpu_ms.at(c) / std::max(p.cpu_ms, 1e-9));
        line += buf;
      }
      std::fprintf(stderr, "  %-11s %9.1f ms wall %9.1f ms CPU (%4.1f%% of the forward): %s\n",
                   p.part.c_str(), p.ms, p.cpu_ms, 100.0 * p.ms / std::max(all.ms, 1e-9),
                   line.c_str());
    }
    // The aggregator's costliest ops by CPU time: where a class's time goes.
    std::vector<std::pair<double, std::string>> top;
    for (const auto& [op, t] : parts.front().by_op) top.emplace_back(t.cpu_ms, op);
    std::sort(top.rbegin(), top.rend());
    std::string line;
    for (std::size_t i = 0; i < std::min<std::size_t>(top.size(), 12); ++i) {
      char buf[128];
      std::snprintf(buf, sizeof(buf), "%s%s %.0f", i == 0 ? "" : ", ", top[i].second.c_str(),
                    top[i].first);
      line += buf;
    }
    std::fprintf(stderr, "  aggregator ops by CPU ms: %s\n", line.c_str());
  }
  const bool main_mode = modes.front();  // with the point head unless --point-head off
  const double median_ms = median(times[main_mode]);
  const double cpu_median = median(cpu_times[main_mode]);
  const FlopBreakdown flops = countGflop(config, args.frames, args.height, args.width);
  const double gflop = flops.total() - (main_mode ? 0.0 : flops.point_head);  // what ran
  // Both peaks before the roof, whose operands are not the engine's.
  const double rss = peakRssMb();
  const GpuMemory gpu = gpuPeak(device);
  const double achieved_gflops = gflop / (median_ms / 1000.0);
  const int64_t roof_n = args.roof >= 0 ? args.roof : device.is_cuda() ? kRoofCuda : kRoofCpu;
  GemmRoof roof;
  if (roof_n > 0) {
    std::fprintf(stderr, "timing the GEMM roof (%ldx%ld, %s)...\n", static_cast<long>(roof_n),
                 static_cast<long>(roof_n), args.dtype.c_str());
    try {
      roof = measureGemmRoof(roof_n, dtype, device);
    } catch (const c10::Error& e) {
      // e.g. a dtype this device's mm lacks: the engine's numbers still come out.
      std::fprintf(stderr, "  GEMM roof not measured: %s\n", e.what_without_backtrace());
    } catch (const Error& e) {  // cpuGemm: oneDNN reported a failure
      std::fprintf(stderr, "  GEMM roof not measured: %s\n", e.what());
    }
  }
  const double roof_fraction = roof.n > 0 ? achieved_gflops / roof.gflops : -1.0;
  // The same ratio in process CPU time: robust to a shared machine (idle OpenMP workers wait
  // passively), but blind to cores the forward leaves idle, which only the wall ratio sees. CPU
  // only: on CUDA the host's time says nothing of the GPU's.
  const double roof_cpu_fraction =
      roof.n > 0 && !device.is_cuda()
          ? (gflop / (cpu_median / 1000.0)) / (roof.gflops * roof.ms / roof.cpu_ms)
          : -1.0;
  if (device.is_cuda()) {
    std::fprintf(stderr, "  peak GPU memory: %.0f MB allocated, %.0f MB reserved\n",
                 gpu.allocated_mb, gpu.reserved_mb);
  }
  std::fprintf(stderr,
               "%s, %d frames %dx%d -> %ldx%ld, %s, %d threads on %s\n"
               "  ms per window (median of %d): %.1f wall, %.1f CPU (all threads)\n  frames/s: "
               "%.3f\n  peak RSS: %.0f MB\n"
               "  GFLOP per window: %.1f (encoder %.1f, fusion %.1f, aggregator %.1f, camera %.2f, "
               "depth %.1f, point %.1f)\n  achieved: %.1f GFLOP/s\n"
               "  cancel: %d check points, longest stretch between two %.1f ms (after %s)\n",
               arch.c_str(), args.frames, args.width, args.height, static_cast<long>(out_w),
               static_cast<long>(out_h), args.dtype.c_str(), at::get_num_threads(),
               args.device.c_str(), args.repeats, median_ms, cpu_median,
               args.frames * 1000.0 / median_ms, rss, gflop, flops.encoder, flops.fusion,
               flops.aggregator, flops.camera_head, flops.depth_head, flops.point_head,
               achieved_gflops, gaps.checks, gaps.max_ms, gaps.max_after.c_str());
  if (roof.n > 0) {
    // In bf16 the heads run partly in fp32; the fraction is still of the bf16 roof.
    std::fprintf(stderr,
                 "  GEMM roof (%ldx%ld %s, %s, median of %d): %.1f GFLOP/s (%.1f ms wall, "
                 "%.1f ms CPU); the engine achieves %.1f%% of it\n",
                 static_cast<long>(roof.n), static_cast<long>(roof.n), roof.gemm.c_str(),
                 args.dtype.c_str(), kRoofRepeats, roof.gflops, roof.ms, roof.cpu_ms,
                 100.0 * roof_fraction);
    if (roof_cpu_fraction >= 0.0) {
      std::fprintf(stderr, "  per CPU second (all threads): %.1f%% of the roof's\n",
                   100.0 * roof_cpu_fraction);
    }
  }
  nlohmann::json result = {{"arch", arch},
                           {"frames", args.frames},
                           {"width", args.width},
                           {"height", args.height},
                           {"output_width", out_w},
                           {"output_height", out_h},
                           {"dtype", args.dtype},
                           {"device", args.device},
                           {"threads", at::get_num_threads()},
                           {"repeats", args.repeats},
                           {"parameters", params},
                           {"point_head", main_mode},
                           {"ms_per_window", median_ms},
                           {"cpu_ms_per_window", cpu_median},
                           {"frames_per_s", args.frames * 1000.0 / median_ms},
                           {"peak_rss_mb", rss},
                           {"peak_gpu_allocated_mb", orNull(gpu.allocated_mb)},
                           {"peak_gpu_reserved_mb", orNull(gpu.reserved_mb)},
                           {"weights", args.perturb           ? "perturbed"
                                       : args.weights.empty() ? "initial"
                                                              : args.weights},
                           {"torch_version", TORCH_VERSION},
                           {"gflop_per_window", gflop},
                           {"achieved_gflops", achieved_gflops},
                           {"roof_n", roof.n},
                           {"roof_gemm", roof.n > 0 ? nlohmann::json(roof.gemm) : nlohmann::json()},
                           {"roof_gflops", orNull(roof.gflops)},
                           {"roof_ms", orNull(roof.ms)},
                           {"roof_cpu_ms", orNull(roof.cpu_ms)},
                           {"roof_fraction", orNull(roof_fraction)},
                           {"roof_cpu_fraction", orNull(roof_cpu_fraction)},
                           {"cancel_checks", gaps.checks},
                           {"max_cancel_gap_ms", gaps.max_ms},
                           {"max_cancel_gap_after", gaps.max_after}};
  if (modes.size() == 2) {
    const double off_ms = median(times[0]), off_cpu_ms = median(cpu_times[0]);
    std::fprintf(stderr,
                 "  without the point head (median of %d): %.1f ms wall (%.1f%% less), %.1f ms "
                 "CPU (%.1f%% less)\n",
                 args.repeats, off_ms, 100.0 * (1.0 - off_ms / median_ms), off_cpu_ms,
                 100.0 * (1.0 - off_cpu_ms / cpu_median));
    result["ms_per_window_without_point_head"] = off_ms;
    result["cpu_ms_per_window_without_point_head"] = off_cpu_ms;
  }
  if (!parts.empty()) {
    nlohmann::json profile = nlohmann::json::object();
    for (const PartProfile& p : parts) {
      profile[p.part] = {{"ms", p.ms},
                         {"cpu_ms", p.cpu_ms},
                         {"class_ms", p.class_ms},
                         {"class_cpu_ms", p.class_cpu_ms}};
    }
    result["profile"] = profile;
  }
  std::cout << result.dump() << std::endl;
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  carve::engine::reexecWithTunedBlas(argv);
  try {
    return run(parse(argc, argv));
  } catch (const carve::Error& e) {
    std::cerr << "carve_bench_engine: " << e.what() << "\n";
    usage();
    return 2;
  } catch (const std::exception& e) {
    std::cerr << "carve_bench_engine: " << e.what() << "\n";
    return 1;
  }
}
