#include "carve_ros/core/stream/engine_factory.h"

#include <gtest/gtest.h>

#include "carve_ros/core/common/error.h"

namespace carve::stream {
namespace {

std::string errorOf(const EngineSpec& spec) {
  try {
    makeWindowEngine(spec);
  } catch (const Error& e) {
    return e.what();
  }
  return "";
}

EngineSpec networkSpec() {
  EngineSpec spec;
  spec.weights = "/nonexistent/model.safetensors";  // validate() does not touch the disk
  return spec;
}

TEST(EngineFactoryTest, GroundTruthEngineIsBuiltFromItsCorruptionString) {
  EngineSpec spec;
  spec.kind = "groundtruth";
  spec.corrupt = "depth=0.02,trans=0.01,rot=0.5,fov=0.03,seed=3";
  const auto engine = makeWindowEngine(spec);
  ASSERT_NE(engine, nullptr);
  EXPECT_EQ(engine->name(), "groundtruth");
}

TEST(EngineFactoryTest, BadSpecsNameTheProblem) {
  EngineSpec spec;
  spec.kind = "magic";
  EXPECT_EQ(errorOf(spec), "engine is 'magic'; valid: network, groundtruth");
  spec.kind = "network";
  EXPECT_NE(errorOf(spec).find("weights is empty"), std::string::npos);
  spec.weights = "/nonexistent/model.safetensors";
  EXPECT_NE(errorOf(spec).find("/nonexistent/model.safetensors"), std::string::npos);
  spec = EngineSpec();
  spec.kind = "groundtruth";
  spec.corrupt = "depht=0.1";
  EXPECT_NE(errorOf(spec).find("depht"), std::string::npos);
}

// One names table per setting: the spec accepts exactly what the Runner accepts (cuda:N was
// accepted by the Runner but refused by the nodelet), with the field named as the user writes it.
TEST(EngineFactoryTest, ValidateUsesOneNamesTablePerSetting) {
  EXPECT_EQ(networkSpec().validate(), "");
  std::string kinds;
  for (const auto& [name, kind] : engineKindNames()) kinds += name + " ";
  EXPECT_EQ(kinds, "network groundtruth ");
  for (const char* device : {"cpu", "cuda", "cuda:0", "cuda:1", "cuda:12"}) {
    EngineSpec spec = networkSpec();
    spec.device = device;
    EXPECT_EQ(spec.validate(), "") << device;
  }
  EngineSpec spec = networkSpec();
  spec.device = "gpu";
  EXPECT_EQ(spec.validate(), "device is 'gpu'; valid: cpu, cuda, cuda:N");
  spec.device = "cuda:-1";
  EXPECT_EQ(spec.validate(), "device is 'cuda:-1'; valid: cpu, cuda, cuda:N");
  spec = networkSpec();
  spec.dtype = "fp64";
  EXPECT_EQ(spec.validate(), "dtype is 'fp64'; valid: fp32, bf16, fp16");
  spec.dtype = "fp16";
  EXPECT_NE(spec.validate().find("fp16 needs CUDA"), std::string::npos);
  spec.device = "cuda:1";
  EXPECT_EQ(spec.validate(), "");
  spec = networkSpec();
  spec.mode = "stretch";
  EXPECT_EQ(spec.validate(), "mode is 'stretch'; valid: crop, pad");
  spec = networkSpec();
  spec.threads = -1;
  EXPECT_NE(spec.validate().find("threads is -1"), std::string::npos);
  // The same messages come out of makeWindowEngine.
  spec = networkSpec();
  spec.device = "gpu";
  EXPECT_EQ(errorOf(spec), spec.validate());

  // groundtruth: names are still names, weights are refused, the corruption string is parsed.
  EngineSpec gt;
  gt.kind = "groundtruth";
  EXPECT_EQ(gt.validate(), "");
  EXPECT_EQ(gt.engineKind(), EngineKind::kGroundTruth);
  gt.dtype = "fp16";  // on cpu: harmless, no network runs
  EXPECT_EQ(gt.validate(), "");
  gt.device = "tpu";
  EXPECT_EQ(gt.validate(), "device is 'tpu'; valid: cpu, cuda, cuda:N");
  gt.device = "cpu";
  gt.weights = "model.safetensors";
  EXPECT_NE(gt.validate().find("engine groundtruth takes none"), std::string::npos);
  gt.weights.clear();
  gt.corrupt = "depth=-1";
  EXPECT_NE(gt.validate().find("corrupt is 'depth=-1'"), std::string::npos);
  gt.kind = "magic";
  EXPECT_THROW(gt.engineKind(), Error);
}

TEST(EngineFactoryTest, ProcessWideSettingsAreOptIn) {
  const EngineSpec nodelet;  // the nodelet's defaults change nothing process-wide
  EXPECT_EQ(nodelet.threads, 0);
  EXPECT_FALSE(nodelet.tune_allocator);
  EngineSpec tool;
  tool.useWholeProcess();
  EXPECT_GE(tool.threads, 1);
  EXPECT_TRUE(tool.tune_allocator);
  EngineSpec four;
  four.threads = 4;
  four.useWholeProcess();
  EXPECT_EQ(four.threads, 4);
}

}  // namespace
}  // namespace carve::stream
