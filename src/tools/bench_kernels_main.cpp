// carve_bench_kernels: Google Benchmark of the engine's CPU kernels, each next to its
// baseline in the same run.
//   softmax: the AVX-512 kernel against the portable one (cpu_softmax.h), float32 and bf16
//            outputs, one tile of scores as the attention sees it (232 queries x 2082 keys);
//   linear: a VGGT-1B MLP layer (2082 tokens, 1024 -> 4096, bias) through carve::engine::linear
//            against at::linear, in float32 and bf16;
//   layer norm: bf16 rows of 1024 (a block's norms) and of 64 (its q/k norms), the engine's
//            kernel (cpu_layer_norm.h) against LibTorch's;
//   attention: VGGT-1B's global attention over 2 frames at 518x392 ([1, 16, 2082, 64]) in
//            float32 and bf16, in the tiles attentionTileRows() chooses against the 62-row
//            tiles of the former 512 KiB rule.
// Threads: every core, as the engine's tools. Standard Google Benchmark flags, e.g.
//   carve_bench_kernels --benchmark_min_time=0.5
#include <benchmark/benchmark.h>

#include <random>
#include <vector>

#include <ATen/ATen.h>
#include <ATen/Parallel.h>

#include "carve_ros/core/engine/attention.h"
#include "carve_ros/core/engine/cpu_gemm.h"
#include "carve_ros/core/engine/cpu_layer_norm.h"
#include "carve_ros/core/engine/cpu_runtime.h"
#include "carve_ros/core/engine/cpu_softmax.h"

namespace {

using carve::engine::SoftmaxKernel;

constexpr int64_t kHeads = 16, kTokens = 2082, kHeadDim = 64;
constexpr int64_t kFormerTileRows = 62;  // 512 KiB of scores over 2082 keys

std::vector<float> scores(int64_t rows, int64_t n) {
  std::mt19937 rng(1);
  std::normal_distribution<float> score(0.0F, 4.0F);
  std::vector<float> x(static_cast<std::size_t>(rows * n));
  for (float& v : x) v = score(rng);
  return x;
}

SoftmaxKernel kernelOf(const benchmark::State& state) {
  return state.range(0) == 1 ? carve::engine::bestSoftmaxKernel() : SoftmaxKernel::kPortable;
}

void BM_SoftmaxFloat32(benchmark::State& state) {
  const int64_t rows = carve::engine::attentionTileRows(kTokens, kTokens);
  const std::vector<float> x = scores(rows, kTokens);
  std::vector<float> e(x.size()), inv_sum(static_cast<std::size_t>(rows));
  for (auto _ : state) {
    e = x;  // in place: start from the scores each time (a copy, in both kernels' figures)
    carve::engine::expRowsInPlace(e.data(), rows, kTokens, inv_sum.data(), kernelOf(state));
    benchmark::DoNotOptimize(e.data());
  }
  state.SetItemsProcessed(state.iterations() * rows * kTokens);
}

void BM_SoftmaxToBfloat16(benchmark::State& state) {
  const int64_t rows = carve::engine::attentionTileRows(kTokens, kTokens);
  const std::vector<float> x = scores(rows, kTokens);
  std::vector<c10::BFloat16> y(x.size());
  std::vector<float> inv_sum(static_cast<std::size_t>(rows));
  for (auto _ : state) {
    carve::engine::expRowsToBf16(x.data(), rows, kTokens, y.data(), inv_sum.data(),
                                 kernelOf(state));
    benchmark::DoNotOptimize(y.data());
  }
  state.SetItemsProcessed(state.iterations() * rows * kTokens);
}

// range(0): 0 float32, 1 bf16; range(1): 0 the former 62-row tiles, 1 attentionTileRows().
void BM_GlobalAttention(benchmark::State& state) {
  const at::ScalarType dtype = state.range(0) == 1 ? at::kBFloat16 : at::kFloat;
  at::manual_seed(0);
  const at::Tensor q = at::randn({1, kHeads, kTokens, kHeadDim}).to(dtype);
  const at::Tensor k = at::randn({1, kHeads, kTokens, kHeadDim}).to(dtype);
  const at::Tensor v = at::randn({1, kHeads, kTokens, kHeadDim}).to(dtype);
  const int64_t tile =
      state.range(1) == 1 ? carve::engine::attentionTileRows(kTokens, kTokens) : kFormerTileRows;
  for (auto _ : state) {
    benchmark::DoNotOptimize(carve::engine::attentionWithTileRows(q, k, v, tile));
  }
  const double flop = 4.0 * kHeads * kTokens * kTokens * kHeadDim;
  state.counters["GFLOP/s"] = benchmark::Counter(
      flop * 1e-9 * static_cast<double>(state.iterations()), benchmark::Counter::kIsRate);
  state.counters["tile_rows"] = static_cast<double>(tile);
}

// range(0): 0 float32, 1 bf16; range(1): 0 at::linear, 1 carve::engine::linear.
void BM_MlpLinear(benchmark::State& state) {
  const at::ScalarType dtype = state.range(0) == 1 ? at::kBFloat16 : at::kFloat;
  at::manual_seed(0);
  torch::nn::Linear layer(torch::nn::LinearOptions(1024, 4096));
  layer->to(dtype);
  const at::Tensor x = at::randn({1, kTokens, 1024}).to(dtype);
  for (auto _ : state) {
    benchmark::DoNotOptimize(state.range(1) == 1 ? carve::engine::linear(x, layer)
                                                 : at::linear(x, layer->weight, layer->bias));
  }
  const double flop = 2.0 * kTokens * 1024 * 4096;
  state.counters["GFLOP/s"] = benchmark::Counter(
      flop * 1e-9 * static_cast<double>(state.iterations()), benchmark::Counter::kIsRate);
}

// range(0): the row width (1024 or 64); range(1): 0 LibTorch's layer_norm, 1 the engine's.
void BM_LayerNormBfloat16(benchmark::State& state) {
  const int64_t width = state.range(0);
  torch::nn::LayerNorm norm(torch::nn::LayerNormOptions({width}));
  norm->to(at::kBFloat16);
  at::manual_seed(0);
  const at::Tensor x = at::randn({kTokens * 1024 / width, width}).to(at::kBFloat16);
  for (auto _ : state) {
    benchmark::DoNotOptimize(state.range(1) == 1 ? carve::engine::layerNorm(x, norm)
                                                 : norm->forward(x));
  }
  state.SetItemsProcessed(state.iterations() * x.numel());
}

BENCHMARK(BM_SoftmaxFloat32)->ArgName("avx512")->Arg(0)->Arg(1);
BENCHMARK(BM_SoftmaxToBfloat16)->ArgName("avx512")->Arg(0)->Arg(1);
BENCHMARK(BM_LayerNormBfloat16)
    ->ArgNames({"width", "engine"})
    ->ArgsProduct({{1024, 64}, {0, 1}})
    ->UseRealTime();
BENCHMARK(BM_MlpLinear)
    ->ArgNames({"bf16", "engine"})
    ->ArgsProduct({{0, 1}, {0, 1}})
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();
BENCHMARK(BM_GlobalAttention)
    ->ArgNames({"bf16", "chosen_tiles"})
    ->ArgsProduct({{0, 1}, {0, 1}})
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();

}  // namespace

int main(int argc, char** argv) {
  // As every engine tool: all cores (LibTorch would start with the physical ones, 1 here).
  carve::engine::configureCpuRuntime(carve::engine::hardwareThreads(), /*tune_allocator=*/true);
  benchmark::Initialize(&argc, argv);
  if (benchmark::ReportUnrecognizedArguments(argc, argv)) return 1;
  benchmark::AddCustomContext("libtorch_threads", std::to_string(at::get_num_threads()));
  benchmark::AddCustomContext(
      "softmax_kernel",
      carve::engine::bestSoftmaxKernel() == SoftmaxKernel::kAvx512 ? "avx512" : "portable");
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  return 0;
}
