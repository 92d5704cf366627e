#include "carve_ros/core/engine/runner.h"

#include <chrono>
#include <cstring>
#include <filesystem>

#include <ATen/ATen.h>
#include <ATen/Parallel.h>
#include <c10/core/InferenceMode.h>
#include <torch/cuda.h>

#include "carve_ros/core/common/error.h"
#include "carve_ros/core/common/log.h"
#include "carve_ros/core/engine/cancel_token.h"
#include "carve_ros/core/engine/cpu_runtime.h"
#include "carve_ros/core/engine/engine_settings.h"
#include "carve_ros/core/engine/image_tensor.h"
#include "carve_ros/core/engine/model_config.h"
#include "carve_ros/core/engine/pose_decoding.h"
#include "carve_ros/core/engine/preprocess.h"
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

cv::Mat toMat(const at::Tensor& frame, int channels) {  // [h,w] or [h,w,c] float32 CPU
  const at::Tensor t = frame.contiguous();
  cv::Mat mat(static_cast<int>(t.size(0)), static_cast<int>(t.size(1)), CV_32FC(channels));
  std::memcpy(mat.data, t.data_ptr<float>(), t.numel() * sizeof(float));
  return mat;
}

}  // namespace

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

std::vector<NamedTensor> RunnerOutput::named() const {
  return {{"pose_enc", pose_enc},
          {"depth", depth},
          {"depth_conf", depth_conf},
          {"world_points", world_points},
          {"world_points_conf", world_points_conf},
          {"extrinsic", extrinsic},
          {"intrinsic", intrinsic},
          {"unprojected_points", unprojected_points},
          {"images", images}};
}

struct Runner::Impl {
  RunnerConfig config;
  ModelConfig model_config;
  PreprocessConfig preprocess;
  at::Device device{at::kCPU};
  Vggt model{nullptr};
  std::string load_summary;
  CancelToken cancel;  // the model holds its address: Impl never moves
};

Runner::Runner(const RunnerConfig& config) : impl_(std::make_unique<Impl>()) {
  if (const std::string error = config.validate(); !error.empty()) {
    throw Error("runner config: " + error);
  }
  Impl& impl = *impl_;
  impl.config = config;
  // Process-wide, so only when asked (cpu_runtime.h): a nodelet manager keeps its settings.
  configureCpuRuntime(config.threads, config.tune_allocator);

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
  impl.preprocess.mode = preprocessModeFromString(config.mode);
  impl.preprocess.target_size_px = impl.model_config.img_size;
  impl.preprocess.patch_size_px = impl.model_config.patch_size;

  const auto start = std::chrono::steady_clock::now();
  impl.model = Vggt(impl.model_config);
  impl.model->to(impl.device);
  impl.model->eval();
  const SafetensorsFile file = SafetensorsFile::open(config.weights);
  const KeyMapping mapping =
      config.key_mapping.empty() ? KeyMapping{} : KeyMapping::fromJsonFile(config.key_mapping);
  impl.load_summary = loadWeights(*impl.model, file, mapping).summary();
  impl.model->setBackboneDtype(dtype);
  impl.model->setCancelToken(&impl.cancel);
  CARVE_LOG(kInfo) << "engine " << engineName() << " on " << impl.device.str() << " ("
                   << config.dtype << ", " << threads() << " threads"
                   << (config.threads > 0 ? "" : " as the process had them")
                   << (config.tune_allocator ? ", tuned allocator" : "")
                   << "): " << impl.load_summary << " from " << config.weights << " in "
                   << msSince(start) << " ms";
}

Runner::Runner(Runner&&) noexcept = default;
Runner& Runner::operator=(Runner&&) noexcept = default;
Runner::~Runner() = default;

const RunnerConfig& Runner::config() const { return impl_->config; }
std::string Runner::engineName() const { return impl_->model_config.architecture; }
std::string Runner::loadSummary() const { return impl_->load_summary; }
int Runner::threads() const { return at::get_num_threads(); }
void Runner::cancel() { impl_->cancel.cancel(); }
void Runner::clearCancel() { impl_->cancel.clear(); }
CancelToken& Runner::cancelToken() { return impl_->cancel; }

RunnerOutput Runner::runTensors(const at::Tensor& images) {
  const int patch = impl_->model_config.patch_size;
  if (images.dim() != 4 || images.size(1) != 3 || images.size(0) < 1 ||
      images.size(2) % patch != 0 || images.size(3) % patch != 0) {
    throw Error("runner input: expected images [S,3,H,W] with S >= 1 and H, W multiples of " +
                std::to_string(patch) + ", got " + std::string(c10::str(images.sizes())));
  }
  impl_->cancel.check("forward");
  c10::InferenceMode guard;
  const auto start = std::chrono::steady_clock::now();
  RunnerOutput out;
  out.images = images.to(at::kCPU, at::kFloat).contiguous();
  VggtOutput raw = impl_->model->forward(images.to(impl_->device, at::kFloat));
  const auto cpu = [](const at::Tensor& t) { return t.to(at::kCPU, at::kFloat).contiguous(); };
  out.pose_enc = cpu(raw.pose_enc);
  out.depth = cpu(raw.depth);
  out.depth_conf = cpu(raw.depth_conf);
  out.world_points = cpu(raw.world_points);
  out.world_points_conf = cpu(raw.world_points_conf);
  const int h = static_cast<int>(out.depth.size(1));
  const int w = static_cast<int>(out.depth.size(2));
  const DecodedCameras cameras = decodePoseEncoding(out.pose_enc, h, w);
  out.extrinsic = cameras.extrinsic;
  out.intrinsic = cameras.intrinsic;
  out.unprojected_points = unprojectDepth(out.depth, out.extrinsic, out.intrinsic);
  out.inference_ms = msSince(start);
  return out;
}

WindowPrediction Runner::run(const std::vector<cv::Mat>& rgb) {
  const std::vector<PreprocessedImage> images = preprocessImages(rgb, impl_->preprocess);
  const RunnerOutput out = runTensors(imagesToTensor(images));
  WindowPrediction prediction;
  prediction.engine_name = engineName();
  prediction.inference_ms = out.inference_ms;
  const int h = static_cast<int>(out.depth.size(1));
  const int w = static_cast<int>(out.depth.size(2));
  const at::Tensor extrinsic = out.extrinsic.to(at::kDouble);
  const at::Tensor intrinsic = out.intrinsic.to(at::kDouble);
  for (std::size_t s = 0; s < images.size(); ++s) {
    const auto i = static_cast<std::int64_t>(s);
    FramePrediction frame;
    frame.depth = toMat(out.depth[i].squeeze(-1), 1);
    frame.depth_conf = toMat(out.depth_conf[i], 1);
    frame.world_points = toMat(out.world_points[i], 3);
    frame.world_points_conf = toMat(out.world_points_conf[i], 1);
    const at::Tensor extrinsic_i = extrinsic[i];
    const auto e = extrinsic_i.accessor<double, 2>();
    for (int r = 0; r < 3; ++r) {
      for (int c = 0; c < 4; ++c) frame.T_C_W(r, c) = e[r][c];
    }
    const at::Tensor intrinsic_i = intrinsic[i];
    const auto k = intrinsic_i.accessor<double, 2>();
    frame.camera = geometry::PinholeCamera{k[0][0], k[1][1], k[0][2], k[1][2], w, h};
    frame.preprocess = images[s].info;
    frame.rgb = images[s].rgb;
    prediction.frames.push_back(std::move(frame));
  }
  return prediction;
}

}  // namespace carve::engine
