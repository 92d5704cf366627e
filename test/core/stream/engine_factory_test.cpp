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
  EXPECT_NE(errorOf(spec).find("engine 'magic' is unknown; valid: network, groundtruth"),
            std::string::npos);
  spec.kind = "network";
  EXPECT_NE(errorOf(spec).find("needs weights"), std::string::npos);
  spec.weights = "/nonexistent/model.safetensors";
  EXPECT_NE(errorOf(spec).find("/nonexistent/model.safetensors"), std::string::npos);
  spec = EngineSpec();
  spec.kind = "groundtruth";
  spec.corrupt = "depht=0.1";
  EXPECT_NE(errorOf(spec).find("depht"), std::string::npos);
}

}  // namespace
}  // namespace carve::stream
