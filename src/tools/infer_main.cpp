// carve_infer (scripts/carve infer): run the network on a window of images and write every
// output tensor, float32, named as the reference fixture's expected.safetensors.
//
// Built with CARVE_NO_OPENCV (the LibTorch-only build, cmake/standalone_engine) it takes its
// frames from --inputs only: decoding and preprocessing image files need OpenCV.
#include <algorithm>
#include <cctype>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <iostream>
#include <string>
#include <vector>

#include <ATen/ATen.h>
#include <c10/util/Exception.h>
#include <nlohmann/json.hpp>

#include "carve_ros/core/common/error.h"
#include "carve_ros/core/engine/runner_output.h"
#include "carve_ros/core/engine/safetensors.h"
#include "carve_ros/core/engine/safetensors_writer.h"
#include "carve_ros/core/engine/tensor_runner.h"
#include "carve_ros/core/engine/weights.h"
#ifndef CARVE_NO_OPENCV
#include "carve_ros/core/engine/image_tensor.h"
#include "carve_ros/core/engine/model_config.h"
#include "carve_ros/core/engine/preprocess.h"
#endif

namespace {

namespace fs = std::filesystem;
using carve::engine::RunnerConfig;

constexpr const char* kUsage =
    R"(usage: carve infer --weights W [--config C] (--images F... | --image-dir D) [--inputs T]
                   [--mode crop|pad] [--device cpu|cuda] [--dtype fp32|bf16|fp16]
                   [--threads N] [--key-mapping M] [--compare E [--tolerance R]]
                   --out OUT.safetensors

Runs VGGT/CARVE on one window of frames (in the order given) and writes float32 tensors
pose_enc, depth, depth_conf, world_points, world_points_conf, extrinsic, intrinsic,
unprojected_points and images (the preprocessed input) to OUT.

  --weights W       model.safetensors (VGGT-1B or a CARVE checkpoint)
  --config C        config.json with the network's hyper-parameters (default: VGGT-1B)
  --images F...     image files (PNG, JPEG, ...), one window
  --image-dir D     every image file in D, sorted by name
  --inputs T        take `images` [S,3,H,W] in [0,1] from the safetensors file T instead of
                    preprocessing the image files (for strict model parity; the only source of
                    frames in a build without OpenCV)
  --mode M          preprocessing: crop (default; width 518) or pad (518x518, white)
  --device D        cpu (default), cuda or cuda:N
  --dtype P         backbone precision: fp32 (default), bf16, fp16 (CUDA only); heads run fp32
  --threads N       CPU threads (default 0 = all cores)
  --key-mapping M   JSON file renaming/ignoring checkpoint tensor prefixes
  --out OUT         output .safetensors file (optional with --compare)
  --compare E       compare every output with the tensor of the same name in E (a reference's
                    expected.safetensors): max abs error against R * max|expected| + 1e-5, the
                    parity test's bound; prints one JSON line on stdout
  --tolerance R     relative tolerance for --compare (default 1e-3, the parity test's)
  --help            this text
Timing goes to stderr. Exit status: 0 ok, 1 error, 2 bad arguments, 3 outputs beyond the
--compare tolerance.)";

struct Args {
  RunnerConfig runner;
  std::vector<std::string> images;
  std::string image_dir;
  std::string inputs;
  std::string out;
  std::string compare;
  double tolerance = 1e-3;
};

struct UsageError {
  std::string message;
};

bool isImageFile(const fs::path& path) {
  std::string ext = path.extension().string();
  std::transform(ext.begin(), ext.end(), ext.begin(),
                 [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  for (const char* known : {".png", ".jpg", ".jpeg", ".bmp", ".tif", ".tiff", ".webp"}) {
    if (ext == known) return true;
  }
  return false;
}

Args parseArgs(int argc, char** argv) {
  Args args;
  const auto value = [&](int& i) -> std::string {
    const std::string flag = argv[i];
    if (i + 1 >= argc || std::string(argv[i + 1]).rfind("--", 0) == 0) {
      throw UsageError{flag + " needs a value"};
    }
    return argv[++i];
  };
  for (int i = 1; i < argc; ++i) {
    const std::string flag = argv[i];
    if (flag == "--weights") {
      args.runner.weights = value(i);
    } else if (flag == "--config") {
      args.runner.config = value(i);
    } else if (flag == "--images") {
      while (i + 1 < argc && std::string(argv[i + 1]).rfind("--", 0) != 0) {
        args.images.push_back(argv[++i]);
      }
      if (args.images.empty()) throw UsageError{"--images needs at least one file"};
    } else if (flag == "--image-dir") {
      args.image_dir = value(i);
    } else if (flag == "--inputs") {
      args.inputs = value(i);
    } else if (flag == "--mode") {
      args.runner.mode = value(i);
    } else if (flag == "--device") {
      args.runner.device = value(i);
    } else if (flag == "--dtype") {
      args.runner.dtype = value(i);
    } else if (flag == "--threads") {
      const std::string text = value(i);
      std::size_t used = 0;
      try {
        args.runner.threads = std::stoi(text, &used);
      } catch (const std::exception&) {
        used = 0;
      }
      if (used != text.size() || args.runner.threads < 0) {
        throw UsageError{"--threads expects a non-negative integer, got '" + text + "'"};
      }
    } else if (flag == "--key-mapping") {
      args.runner.key_mapping = value(i);
    } else if (flag == "--out") {
      args.out = value(i);
    } else if (flag == "--compare") {
      args.compare = value(i);
    } else if (flag == "--tolerance") {
      const std::string text = value(i);
      std::size_t used = 0;
      try {
        args.tolerance = std::stod(text, &used);
      } catch (const std::exception&) {
        used = 0;
      }
      if (used != text.size() || !(args.tolerance >= 0.0)) {
        throw UsageError{"--tolerance expects a non-negative number, got '" + text + "'"};
      }
    } else {
      throw UsageError{"unknown argument '" + flag + "'"};
    }
  }
  if (args.runner.weights.empty()) throw UsageError{"--weights is required"};
  if (args.out.empty() && args.compare.empty()) throw UsageError{"--out or --compare is required"};
  if (!args.images.empty() && !args.image_dir.empty()) {
    throw UsageError{"give either --images or --image-dir, not both"};
  }
  if (args.images.empty() && args.image_dir.empty() && args.inputs.empty()) {
    throw UsageError{"no frames: give --images, --image-dir or --inputs"};
  }
#ifdef CARVE_NO_OPENCV
  if (args.inputs.empty()) {
    throw UsageError{
        "this carve_infer was built without OpenCV (the LibTorch-only build): it cannot decode "
        "--images or --image-dir; give the preprocessed frames with --inputs"};
  }
#endif
  for (const auto& [name, text, valid] :
       {std::tuple<const char*, std::string, std::vector<std::string>>{
            "--mode", args.runner.mode, {"crop", "pad"}},
        {"--dtype", args.runner.dtype, {"fp32", "bf16", "fp16"}}}) {
    if (std::find(valid.begin(), valid.end(), text) == valid.end()) {
      throw UsageError{std::string(name) + " '" + text + "' is unknown"};
    }
  }
  return args;
}

std::vector<std::string> listImages(const std::string& dir) {
  if (!fs::is_directory(dir)) throw carve::Error("image directory '" + dir + "' does not exist");
  std::vector<std::string> files;
  for (const auto& entry : fs::directory_iterator(dir)) {
    if (entry.is_regular_file() && isImageFile(entry.path())) files.push_back(entry.path());
  }
  std::sort(files.begin(), files.end());
  if (files.empty()) throw carve::Error("image directory '" + dir + "' holds no image files");
  return files;
}

double msSince(std::chrono::steady_clock::time_point start) {
  return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start)
      .count();
}

// Every output that `expected_path` also holds (the fixture's extra aggregator layers and our
// `images` are not compared), each within tolerance * max|expected| + 1e-5 (the parity test's
// bound). A NaN anywhere fails.
nlohmann::json compareOutputs(const std::vector<carve::engine::NamedTensor>& outputs,
                              const std::string& expected_path, double tolerance) {
  const auto expected = carve::engine::SafetensorsFile::open(expected_path);
  nlohmann::json tensors = nlohmann::json::object();
  bool pass = true;
  double worst = 0.0;
  for (const auto& [name, tensor] : outputs) {
    if (!expected.contains(name)) continue;
    const at::Tensor want = carve::engine::toTensor(expected.tensor(name)).to(at::kDouble);
    const at::Tensor got = tensor.to(at::kCPU, at::kDouble);
    if (got.sizes() != want.sizes()) {
      throw carve::Error("--compare '" + expected_path + "': " + name + " is " +
                         std::string(c10::str(want.sizes())) + " there but the output is " +
                         std::string(c10::str(got.sizes())));
    }
    const double max_expected = want.abs().max().item<double>();
    const double err = (got - want).abs().max().item<double>();
    const double bound = tolerance * max_expected + 1e-5;
    const bool ok = err <= bound;  // false for NaN
    const double relative = err / std::max(max_expected, 1e-30);
    pass = pass && ok;
    worst = std::isnan(relative) || std::isnan(worst) ? relative + worst  // NaN sticks
                                                      : std::max(worst, relative);
    std::cerr << "  " << name << ": max|expected| " << max_expected << ", max abs err " << err
              << " (bound " << bound << ")" << (ok ? "" : "  BEYOND") << "\n";
    tensors[name] = {{"max_abs_err", err},
                     {"max_abs_expected", max_expected},
                     {"rel_err", relative},
                     {"pass", ok}};
  }
  if (tensors.empty()) {
    throw carve::Error("--compare '" + expected_path + "' holds none of the output tensors");
  }
  return {{"compare", expected_path},
          {"tolerance", tolerance},
          {"max_rel_err", worst},
          {"pass", pass},
          {"tensors", tensors}};
}

int run(const Args& args) {
  using Clock = std::chrono::steady_clock;
  std::vector<std::string> files = args.images;
  if (!args.image_dir.empty()) files = listImages(args.image_dir);

  auto start = Clock::now();
  at::Tensor images;
  if (!args.inputs.empty()) {
    const auto file = carve::engine::SafetensorsFile::open(args.inputs);
    images = carve::engine::toTensor(file.tensor("images")).to(at::kFloat).clone();
    if (!files.empty() && static_cast<std::size_t>(images.size(0)) != files.size()) {
      throw carve::Error("--inputs '" + args.inputs + "' holds " + std::to_string(images.size(0)) +
                         " frames but " + std::to_string(files.size()) + " image files were given");
    }
    std::cerr << "inputs: images " << images.sizes() << " from " << args.inputs << "\n";
  } else {
#ifdef CARVE_NO_OPENCV
    throw carve::Error("no --inputs: this build cannot decode image files");  // parseArgs refuses
#else
    std::vector<cv::Mat> frames;
    for (const std::string& path : files) frames.push_back(carve::engine::loadImageRgb(path));
    carve::engine::PreprocessConfig preprocess;
    preprocess.mode = carve::engine::preprocessModeFromString(args.runner.mode);
    if (!args.runner.config.empty()) {
      // The config may change the input size; the Runner applies it the same way.
      const auto model = carve::engine::ModelConfig::fromFile(args.runner.config);
      preprocess.target_size_px = model.img_size;
      preprocess.patch_size_px = model.patch_size;
    }
    images = carve::engine::imagesToTensor(carve::engine::preprocessImages(frames, preprocess));
    std::cerr << "preprocess: " << files.size() << " images -> " << images.sizes() << " ("
              << args.runner.mode << ") in " << msSince(start) << " ms\n";
#endif
  }

  start = Clock::now();
  RunnerConfig runner_config = args.runner;
  runner_config.useWholeProcess();  // --threads 0 = all cores, tuned allocator (cpu_runtime.h)
  carve::engine::TensorRunner runner(runner_config);
  std::cerr << "load: " << runner.loadSummary() << " in " << msSince(start) << " ms ("
            << args.runner.device << ", " << args.runner.dtype << ", " << runner.threads()
            << " threads)\n";

  const carve::engine::RunnerOutput out = runner.runTensors(images);
  std::cerr << "inference: " << out.inference_ms << " ms for " << images.size(0) << " frames ("
            << images.size(0) * 1000.0 / out.inference_ms << " frames/s)\n";

  if (!args.out.empty()) {
    start = Clock::now();
    carve::engine::writeSafetensors(args.out, out.named());
    std::cerr << "wrote " << args.out << " in " << msSince(start) << " ms\n";
  }
  if (args.compare.empty()) return 0;
  nlohmann::json report = compareOutputs(out.named(), args.compare, args.tolerance);
  report["device"] = args.runner.device;
  report["dtype"] = args.runner.dtype;
  report["frames"] = images.size(0);
  report["inference_ms"] = out.inference_ms;
  std::cout << report.dump() << std::endl;
  return report["pass"].get<bool>() ? 0 : 3;
}

}  // namespace

int main(int argc, char** argv) {
  for (int i = 1; i < argc; ++i) {
    if (std::string(argv[i]) == "--help" || std::string(argv[i]) == "-h") {
      std::cout << kUsage << "\n";
      return 0;
    }
  }
  Args args;
  try {
    args = parseArgs(argc, argv);
  } catch (const UsageError& e) {
    std::cerr << "carve infer: " << e.message << "\n\n" << kUsage << "\n";
    return 2;
  }
  try {
    return run(args);
  } catch (const carve::Error& e) {
    std::cerr << "carve infer: error: " << e.what() << "\n";
  } catch (const c10::Error& e) {
    std::cerr << "carve infer: error (LibTorch): " << e.what_without_backtrace() << "\n";
  } catch (const std::exception& e) {
    std::cerr << "carve infer: error: " << e.what() << "\n";
  }
  return 1;
}
