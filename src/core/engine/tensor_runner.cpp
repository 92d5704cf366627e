#include "carve_ros/core/engine/tensor_runner.h"

#include <chrono>

#include <ATen/ATen.h>
#include <ATen/Parallel.h>
#include <c10/core/InferenceMode.h>
#include <torch/cuda.h>

#include "carve_ros/core/common/error.h"
#include "carve_ros/core/common/log.h"
#include "carve_ros/core/engine/cancel_token.h"
#include "carve_ros/core/engine/cpu_runtime.h"
#include "carve_ros/core/engine/pose_decoding.h"
#include "carve_ros/core/engine/runner_output.h"
#include "carve_ros/core/engine/safetensors.h"
#include "carve_ros/core/engine/vggt.h"
#include "carve_ros/core/engine/weights.h"

namespace carve::engine {
namespace {

double msSince(std::chrono::steady_clock::time_point start) {
  return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start)
      .count();
}

}  // namespace

std::vector<NamedTensor> RunnerOutput::named() const {
  std::vector<NamedTensor> all = {{"pose_enc", pose_enc},
                                  {"depth", depth},
                                  {"depth_conf", depth_conf},
                                  {"world_points", world_points},
                                  {"world_points_conf", world_points_conf},
                                  {"extrinsic", extrinsic},
                                  {"intrinsic", intrinsic},
                                  {"unprojected_points", unprojected_points},
                                  {"images", images}};
  std::vector<NamedTensor> defined;
  for (NamedTensor& t : all) {
    if (t.tensor.defined()) defined.push_back(std::move(t));
  }
  return defined;
}

struct TensorRunner::Impl {
  RunnerConfig config;
  ModelConfig model_config;
  at::Device device{at::kCPU};
  Vggt model{nullptr};
  std::string load_summary;
  CancelToken cancel;  // the model holds its address: Impl never moves
};

TensorRunner::TensorRunner(const RunnerConfig& config) : impl_(std::make_unique<Impl>()) {
  if (const std::string error = config.validate(); !error.empty()) {
    throw Error("runner config: " + error);
  }
  Impl& impl = *impl_;
  impl.config = config;
  // The allocator only, and only when asked (cpu_runtime.h): the threads are set per forward.
  configureCpuRuntime(0, config.tune_allocator);

  if (config.device != "cpu") {
    if (!torch::cuda::is_available()) {
      throw Error("device '" + config.device +
                  "' requested but CUDA is not available (this LibTorch has no CUDA or no GPU "
                  "is visible); use --device cpu");
    }
    try {
      impl.device = at::Device(config.device);
    } catch (const c10::Error&) {
      throw Error("device '" + config.device + "' is not a valid device (expected cuda or cuda:N)");
    }
    if (impl.device.index() >= static_cast<int>(torch::cuda::device_count())) {
      throw Error("device '" + config.device + "': only " +
                  std::to_string(torch::cuda::device_count()) + " CUDA devices are visible");
    }
  }
  const at::ScalarType dtype = parseBackboneDtype(config.dtype);
  impl.model_config = config.config.empty() ? ModelConfig{} : ModelConfig::fromFile(config.config);

  const auto start = std::chrono::steady_clock::now();
  impl.model = Vggt(impl.model_config);
  impl.model->to(impl.device);
  impl.model->eval();
  const SafetensorsFile file = SafetensorsFile::open(config.weights);
  const KeyMapping mapping =
      config.key_mapping.empty() ? KeyMapping{} : KeyMapping::fromJsonFile(config.key_mapping);
  impl.load_summary = loadWeights(*impl.model, file, mapping).summary();
  impl.model->setBackboneDtype(dtype);
  impl.model->setPointHeadEnabled(config.point_head);
  impl.model->setCancelToken(&impl.cancel);
  CARVE_LOG(kInfo) << "engine " << engineName() << " on " << impl.device.str() << " ("
                   << config.dtype << ", " << threads() << " threads"
                   << (config.threads > 0 ? "" : " (every core)")
                   << (config.tune_allocator ? ", tuned allocator" : "")
                   << (config.point_head ? "" : ", point head off") << "): " << impl.load_summary
                   << " from " << config.weights << " in " << msSince(start) << " ms";
}

TensorRunner::TensorRunner(TensorRunner&&) noexcept = default;
TensorRunner& TensorRunner::operator=(TensorRunner&&) noexcept = default;
TensorRunner::~TensorRunner() = default;

const RunnerConfig& TensorRunner::config() const { return impl_->config; }
const ModelConfig& TensorRunner::modelConfig() const { return impl_->model_config; }
std::string TensorRunner::engineName() const { return impl_->model_config.architecture; }
std::string TensorRunner::loadSummary() const { return impl_->load_summary; }
int TensorRunner::threads() const {
  return impl_->config.threads > 0 ? impl_->config.threads : hardwareThreads();
}
void TensorRunner::cancel() { impl_->cancel.cancel(); }
void TensorRunner::clearCancel() { impl_->cancel.clear(); }
CancelToken& TensorRunner::cancelToken() { return impl_->cancel; }

RunnerOutput TensorRunner::runTensors(const at::Tensor& images, const DerivedOutputs& derived) {
  const int patch = impl_->model_config.patch_size;
  if (images.dim() != 4 || images.size(1) != 3 || images.size(0) < 1 ||
      images.size(2) % patch != 0 || images.size(3) % patch != 0) {
    throw Error("runner input: expected images [S,3,H,W] with S >= 1 and H, W multiples of " +
                std::to_string(patch) + ", got " + std::string(c10::str(images.sizes())));
  }
  impl_->cancel.check("forward");
  c10::InferenceMode guard;
  // LibTorch's own pool is sized by physical cores (1 on a 2-vCPU machine) and process-wide.
  const CpuThreadsScope cpu_threads(impl_->device.is_cpu() ? threads() : 0);
  const auto start = std::chrono::steady_clock::now();
  RunnerOutput out;
  if (derived.images) out.images = images.to(at::kCPU, at::kFloat).contiguous();
  VggtOutput raw = impl_->model->forward(images.to(impl_->device, at::kFloat));
  // No copy where the head's output already is float32 on the CPU and contiguous (it is).
  const auto cpu = [](const at::Tensor& t) {
    return t.defined() ? t.to(at::kCPU, at::kFloat).contiguous() : t;
  };
  out.pose_enc = cpu(raw.pose_enc);
  out.depth = cpu(raw.depth);
  out.depth_conf = cpu(raw.depth_conf);
  out.world_points = cpu(raw.world_points);
  out.world_points_conf = cpu(raw.world_points_conf);
  raw = VggtOutput();  // the aggregator's kept layers: the biggest tensors of the forward
  const int h = static_cast<int>(out.depth.size(1));
  const int w = static_cast<int>(out.depth.size(2));
  const DecodedCameras cameras = decodePoseEncoding(out.pose_enc, h, w);
  out.extrinsic = cameras.extrinsic;
  out.intrinsic = cameras.intrinsic;
  if (derived.unprojected_points) {
    out.unprojected_points = unprojectDepth(out.depth, out.extrinsic, out.intrinsic);
  }
  out.inference_ms = msSince(start);
  return out;
}

}  // namespace carve::engine
