#include "carve_ros/core/stream/window_size_planner.h"

#include <gtest/gtest.h>

#include "carve_ros/core/common/error.h"

namespace carve::stream {
namespace {

constexpr double kGiB = 1024.0 * 1024.0 * 1024.0;
constexpr double kMiB = 1024.0 * 1024.0;

EngineMemorySpec vggt(const std::string& dtype, int width = 518, int height = 392) {
  EngineMemorySpec spec;
  spec.model = engine::ModelConfig::named("vggt-1b");
  spec.dtype = dtype;
  spec.input_width = width;
  spec.input_height = height;
  return spec;
}

// shared/fixtures/vggt_tiny/config.json, written out so that no shared file is needed.
engine::ModelConfig tinyConfig() {
  engine::ModelConfig m;
  m.encoder.embed_dim = 64;
  m.encoder.depth = 2;
  m.encoder.num_heads = 4;
  m.aggregator.embed_dim = 64;
  m.aggregator.depth = 4;
  m.aggregator.num_heads = 4;
  m.camera_head.dim_in = 128;
  m.camera_head.trunk_depth = 2;
  m.camera_head.num_heads = 4;
  for (engine::DptHeadConfig* head : {&m.depth_head, &m.point_head}) {
    head->features = 32;
    head->out_channels = {16, 32, 64, 64};
    head->intermediate_layer_idx = {0, 1, 2, 3};
  }
  return m;
}

std::string errorOf(const EngineMemorySpec& spec, double free_bytes,
                    const WindowSizePlannerConfig& config) {
  try {
    planWindowSize(spec, free_bytes, config);
  } catch (const Error& e) {
    return e.what();
  }
  return "";
}

TEST(WindowSizePlannerTest, ParameterCountMatchesTheBuiltNetworks) {
  // carve_bench_engine reports 1190596120 parameters for the built VGGT-1B.
  EXPECT_NEAR(static_cast<double>(parameterCount(engine::ModelConfig::named("vggt-1b"))),
              1190596120.0, 1190596120.0 * 0.002);
  EXPECT_GT(parameterCount(engine::ModelConfig::named("carve-1b")),
            parameterCount(engine::ModelConfig::named("vggt-1b")));
  EXPECT_LT(parameterCount(tinyConfig()), 2'000'000);
}

TEST(WindowSizePlannerTest, ThePredictionCoversEveryMeasuredPeakWithoutWastingMuch) {
  ASSERT_FALSE(measuredPeaks().empty());
  for (const MeasuredPeak& m : measuredPeaks()) {
    EngineMemorySpec spec = vggt(m.dtype, m.width, m.height);
    if (m.arch == "tiny") spec.model = tinyConfig();
    spec.device = m.device;
    const double predicted = predictEngineMemory(spec).peakBytes(m.frames) / kMiB;
    const std::string what = m.arch + " " + m.dtype + " " + std::to_string(m.frames) + " frames";
    EXPECT_GE(predicted, m.peak_mb) << what << ": the model must not under-predict";
    EXPECT_LE(predicted, m.peak_mb * 1.25 + 200.0) << what << ": too pessimistic";
  }
}

TEST(WindowSizePlannerTest, AFakeFreeMemoryGivesTheLargestWindowThatFits) {
  const EngineMemorySpec spec = vggt("fp32");
  const MemoryPrediction prediction = predictEngineMemory(spec);
  WindowSizePlannerConfig config;
  config.overlap = 2;
  const double free_bytes = 10.0 * kGiB;
  const WindowSizePlan plan = planWindowSize(spec, free_bytes, config);
  // 8192 MiB usable; 5774 MiB at 2 frames and 552 MiB per frame up to 8: 6 frames.
  EXPECT_EQ(plan.window_size, 6);
  const double budget = free_bytes * (1.0 - config.safety_fraction) - config.reserve_mb * kMiB;
  EXPECT_DOUBLE_EQ(plan.budget_bytes, budget);
  EXPECT_GE(plan.window_size, config.minWindow());
  EXPECT_LT(plan.window_size, config.max_window);
  EXPECT_LE(prediction.peakBytes(plan.window_size), budget);
  EXPECT_GT(prediction.peakBytes(plan.window_size + 1), budget);
  EXPECT_DOUBLE_EQ(plan.predicted_bytes, prediction.peakBytes(plan.window_size));
  EXPECT_NE(plan.reason.find("window_size auto = " + std::to_string(plan.window_size)),
            std::string::npos)
      << plan.reason;
  EXPECT_NE(plan.reason.find("would need"), std::string::npos) << plan.reason;
  // On CUDA bf16 halves the backbone's weights and activations: a larger window in the same
  // memory. On the CPU it saves little (the header's measurements) and never costs more.
  EngineMemorySpec cuda32 = spec, cuda16 = vggt("bf16");
  cuda32.device = cuda16.device = "cuda";
  EXPECT_GT(planWindowSize(cuda16, free_bytes, config).window_size,
            planWindowSize(cuda32, free_bytes, config).window_size);
  EXPECT_GE(planWindowSize(vggt("bf16"), free_bytes, config).window_size, plan.window_size);
  // Plenty of memory: the cap.
  const WindowSizePlan big = planWindowSize(spec, 1024.0 * kGiB, config);
  EXPECT_EQ(big.window_size, config.max_window);
  EXPECT_NE(big.reason.find("capped at the maximum 32"), std::string::npos) << big.reason;
}

TEST(WindowSizePlannerTest, TheWindowGrowsWithTheFreeMemory) {
  WindowSizePlannerConfig config;
  config.overlap = 2;
  for (const std::string dtype : {"fp32", "bf16"}) {
    int previous = 0;
    for (double gib = 4.0; gib <= 96.0; gib += 0.5) {
      int window = 0;  // not even the smallest fits
      try {
        window = planWindowSize(vggt(dtype), gib * kGiB, config).window_size;
      } catch (const Error&) {
        EXPECT_EQ(previous, 0) << dtype << " failed at " << gib << " GiB after fitting less";
      }
      EXPECT_GE(window, previous) << dtype << " at " << gib << " GiB";
      previous = window;
    }
    EXPECT_EQ(previous, config.max_window) << dtype;
  }
  // The predicted peak itself never falls with more frames.
  const MemoryPrediction prediction = predictEngineMemory(vggt("fp32"));
  for (int s = 1; s < 64; ++s) EXPECT_GE(prediction.peakBytes(s + 1), prediction.peakBytes(s));
}

TEST(WindowSizePlannerTest, TooLittleMemoryIsAnErrorSayingWhatIsMissing) {
  WindowSizePlannerConfig config;
  config.overlap = 2;
  const std::string error = errorOf(vggt("fp32"), 4.0 * kGiB, config);
  EXPECT_NE(error.find("window_size auto: not even the smallest window of 4 frames"),
            std::string::npos)
      << error;
  EXPECT_NE(error.find("it needs"), std::string::npos) << error;
  EXPECT_NE(error.find("4096 MB is free"), std::string::npos) << error;
  EXPECT_NE(error.find("use dtype bf16"), std::string::npos) << error;
  // A larger overlap raises the smallest window.
  config.overlap = 6;
  EXPECT_NE(errorOf(vggt("fp32"), 4.0 * kGiB, config).find("smallest window of 8 frames"),
            std::string::npos);
  config.max_window = 4;
  EXPECT_NE(errorOf(vggt("fp32"), 64.0 * kGiB, config).find("max window 4 is below"),
            std::string::npos);
}

TEST(WindowSizePlannerTest, LoadedWeightsAreNotCountedTwice) {
  EngineMemorySpec spec = vggt("fp32");
  const MemoryPrediction cold = predictEngineMemory(spec);
  spec.weights_loaded = true;
  const MemoryPrediction warm = predictEngineMemory(spec);
  EXPECT_NEAR(cold.peakBytes(8) - warm.peakBytes(8), cold.weights_bytes, 1.0);
  // VGGT-1B in fp32 is ~4.5 GiB of weights. On CUDA bf16 keeps only the heads in fp32; on the
  // CPU the freed fp32 memory stays in the heap (measured), so the CPU counts fp32.
  EXPECT_NEAR(cold.weights_bytes / kGiB, 4.44, 0.05);
  EXPECT_DOUBLE_EQ(predictEngineMemory(vggt("bf16")).weights_bytes, cold.weights_bytes);
  EngineMemorySpec cuda = vggt("bf16");
  cuda.device = "cuda";
  EXPECT_LT(predictEngineMemory(cuda).weights_bytes, 0.65 * cold.weights_bytes);
  EXPECT_NEAR(predictEngineMemory(cuda).load_bytes, cold.load_bytes + 472.0 * kMiB, 1.0)
      << "built in fp32 first, plus the CUDA context instead of the CPU runtime";
}

TEST(WindowSizePlannerTest, BytesPerFrameFallOncePastTheDptChunk) {
  const MemoryPrediction p = predictEngineMemory(vggt("fp32"));
  EXPECT_GT(p.bytesPerFrame(4), 2.0 * p.bytesPerFrame(12));
  EXPECT_GT(p.bytesPerFrame(12), 0.0);
  // Larger inputs cost more per frame.
  EXPECT_GT(predictEngineMemory(vggt("fp32", 518, 518)).bytesPerFrame(4), p.bytesPerFrame(4));
}

TEST(WindowSizePlannerTest, BadSpecsNameTheField) {
  EXPECT_NE(vggt("fp32", 500, 392).validate().find("network input must be positive multiples"),
            std::string::npos);
  EngineMemorySpec spec = vggt("fp16");
  EXPECT_NE(spec.validate().find("fp16"), std::string::npos) << "fp16 needs cuda";
  spec.device = "cuda";
  EXPECT_EQ(spec.validate(), "");
  spec.output_width = 640;
  EXPECT_NE(spec.validate().find("output size"), std::string::npos);
  EXPECT_THROW(predictEngineMemory(spec), Error);
}

TEST(WindowSizePlannerTest, ParsesMeminfoText) {
  const std::string meminfo =
      "MemTotal:       24682688 kB\n"
      "MemFree:        18450632 kB\n"
      "MemAvailable:   24110000 kB\n"
      "Buffers:           1024 kB\n";
  ASSERT_TRUE(parseMemAvailable(meminfo).has_value());
  EXPECT_DOUBLE_EQ(*parseMemAvailable(meminfo), 24110000.0 * 1024.0);
  EXPECT_FALSE(parseMemAvailable("MemTotal: 1 kB\nMemFree: 1 kB\n").has_value());
  EXPECT_FALSE(parseMemAvailable("MemAvailable: lots\n").has_value());
  EXPECT_FALSE(parseMemAvailable("MemAvailable: 12 GB\n").has_value());
  EXPECT_FALSE(parseMemAvailable("").has_value());
}

TEST(WindowSizePlannerTest, CgroupLimitsAreReadAsHeadroom) {
  EXPECT_FALSE(cgroupHeadroom("max\n", "123\n").has_value());
  EXPECT_FALSE(cgroupHeadroom("", "").has_value());
  EXPECT_FALSE(cgroupHeadroom("9223372036854771712\n", "1000\n").has_value()) << "v1: no limit";
  ASSERT_TRUE(cgroupHeadroom("8589934592\n", "1073741824\n").has_value());
  EXPECT_DOUBLE_EQ(*cgroupHeadroom("8589934592\n", "1073741824\n"), 7.0 * kGiB);
  EXPECT_DOUBLE_EQ(*cgroupHeadroom("1000\n", "5000\n"), 0.0);
}

TEST(WindowSizePlannerTest, ReadsThisMachinesFreeMemory) {
  const FreeMemory free = freeCpuMemory();
  EXPECT_GT(free.bytes, 0.0);
  EXPECT_FALSE(free.source.empty());
  EXPECT_EQ(freeDeviceMemory("cpu").source.empty(), false);
}

TEST(WindowSizePlannerTest, CudaFreeMemoryIsReadOrTheErrorSaysWhatIsMissing) {
  try {
    const FreeMemory free = freeCudaMemory("cuda");
    EXPECT_GT(free.bytes, 0.0);  // a machine with a GPU and the CUDA runtime
    EXPECT_NE(free.source.find("cudaMemGetInfo on cuda"), std::string::npos);
  } catch (const Error& e) {
    const std::string what = e.what();
    EXPECT_NE(what.find("window_size auto on cuda"), std::string::npos) << what;
    EXPECT_NE(what.find("set window_size to a number"), std::string::npos) << what;
  }
  EXPECT_THROW(freeCudaMemory("cuda:x"), Error);
}

TEST(WindowSizePlannerTest, EngineSpecsBecomeTheWorstCaseInput) {
  EngineSpec spec;
  spec.dtype = "bf16";
  const EngineMemorySpec m = engineMemorySpec(spec, /*original_output=*/true);
  EXPECT_EQ(m.input_width, 518);
  EXPECT_EQ(m.input_height, 518);
  EXPECT_EQ(m.output_width, kAssumedOriginalWidth);
  EXPECT_EQ(m.dtype, "bf16");
  EXPECT_EQ(parameterCount(m.model), parameterCount(engine::ModelConfig::named("vggt-1b")));
  spec.config = "/nonexistent/config.json";
  EXPECT_THROW(engineMemorySpec(spec, false), Error);
}

}  // namespace
}  // namespace carve::stream
