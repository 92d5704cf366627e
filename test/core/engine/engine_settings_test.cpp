#include "carve_ros/core/engine/engine_settings.h"

#include <gtest/gtest.h>

#include <string>

#include "carve_ros/core/common/error.h"
#include "carve_ros/core/engine/runner.h"
#include "carve_ros/core/engine/vggt.h"

namespace carve::engine {
namespace {

TEST(EngineSettings, DevicesAreCpuCudaAndCudaWithAnIndex) {
  for (const char* device : {"cpu", "cuda", "cuda:0", "cuda:1", "cuda:15"}) {
    EXPECT_EQ(deviceProblem(device), "") << device;
  }
  EXPECT_EQ(deviceProblem("gpu"), "device is 'gpu'; valid: cpu, cuda, cuda:N");
  for (const char* device :
       {"", "CPU", "cuda:", "cuda:-1", "cuda:01", "cuda:1x", "cuda: 1", "cuda:99999", "cuda1"}) {
    EXPECT_NE(deviceProblem(device).find("valid: cpu, cuda, cuda:N"), std::string::npos)
        << "'" << device << "'";
  }
}

TEST(EngineSettings, DtypesComeFromOneTableAndFp16NeedsCuda) {
  std::string names;
  for (const auto& [name, dtype] : dtypeNames()) names += name + " ";
  EXPECT_EQ(names, "fp32 bf16 fp16 ");
  EXPECT_EQ(dtypeProblem("bf16", "cpu"), "");
  EXPECT_EQ(dtypeProblem("fp16", "cuda:1"), "");
  EXPECT_EQ(dtypeProblem("fp64", "cpu"), "dtype is 'fp64'; valid: fp32, bf16, fp16");
  EXPECT_NE(dtypeProblem("fp16", "cpu").find("fp16 needs CUDA: LibTorch's CPU GEMM has no half"),
            std::string::npos);
  // The network's parser reads the same table.
  for (const auto& [name, dtype] : dtypeNames()) EXPECT_NO_THROW(parseBackboneDtype(name)) << name;
  EXPECT_EQ(parseBackboneDtype("fp16"), at::kHalf);
  EXPECT_THROW(parseBackboneDtype("fp64"), Error);
}

TEST(EngineSettings, ModesAndThreads) {
  EXPECT_EQ(preprocessModeProblem("pad"), "");
  EXPECT_EQ(preprocessModeProblem("stretch"), "mode is 'stretch'; valid: crop, pad");
  EXPECT_EQ(threadsProblem(0), "");
  EXPECT_EQ(threadsProblem(8), "");
  EXPECT_NE(threadsProblem(-1).find("threads is -1"), std::string::npos);
}

// The Runner validates with the same functions: what they accept it accepts, with the same
// message (cuda:1 used to pass the Runner but fail the nodelet).
TEST(EngineSettings, RunnerConfigUsesTheSameChecks) {
  RunnerConfig config;
  config.weights = CARVE_SOURCE_DIR "/package.xml";  // any existing file: only names are tested
  EXPECT_EQ(config.validate(), "");
  config.device = "cuda:1";
  EXPECT_EQ(config.validate(), "");
  config.device = "gpu";
  EXPECT_EQ(config.validate(), deviceProblem("gpu"));
  config.device = "cpu";
  config.dtype = "fp16";
  EXPECT_EQ(config.validate(), dtypeProblem("fp16", "cpu"));
  config.dtype = "fp32";
  config.mode = "stretch";
  EXPECT_EQ(config.validate(), preprocessModeProblem("stretch"));
  config.mode = "crop";
  config.threads = -2;
  EXPECT_EQ(config.validate(), threadsProblem(-2));
}

TEST(EngineSettings, WholeProcessMeansAllCoresAndTheTunedAllocator) {
  RunnerConfig config;
  EXPECT_EQ(config.threads, 0);
  EXPECT_FALSE(config.tune_allocator);
  config.useWholeProcess();
  EXPECT_GE(config.threads, 1);
  EXPECT_TRUE(config.tune_allocator);
  RunnerConfig three;
  three.threads = 3;
  three.useWholeProcess();
  EXPECT_EQ(three.threads, 3);
}

}  // namespace
}  // namespace carve::engine
