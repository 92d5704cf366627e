#include "carve_ros/core/engine/model_config.h"

#include <gtest/gtest.h>

#include <string>

#include "carve_ros/core/common/error.h"
#include "test_support.h"

namespace carve::engine {
namespace {

std::string errorOf(const std::string& json) {
  try {
    ModelConfig::fromJson(json, "cfg.json");
  } catch (const Error& e) {
    return e.what();
  }
  return "";
}

TEST(ModelConfig, EmptyObjectIsVggt1b) {
  const ModelConfig c = ModelConfig::fromJson("{}");
  EXPECT_EQ(c.architecture, "vggt");
  EXPECT_EQ(c.img_size, 518);
  EXPECT_EQ(c.patch_size, 14);
  EXPECT_EQ(c.encoder.embed_dim, 1024);
  EXPECT_EQ(c.encoder.depth, 24);
  EXPECT_EQ(c.encoder.num_heads, 16);
  EXPECT_EQ(c.encoder.num_register_tokens, 4);
  EXPECT_EQ(c.aggregator.depth, 24);
  EXPECT_TRUE(c.aggregator.qk_norm);
  EXPECT_DOUBLE_EQ(c.aggregator.rope_freq, 100.0);
  EXPECT_EQ(c.camera_head.dim_in, 2048);
  EXPECT_EQ(c.camera_head.trunk_depth, 4);
  EXPECT_EQ(c.depth_head.features, 256);
  EXPECT_EQ(c.depth_head.out_channels, (std::vector<int>{256, 512, 1024, 1024}));
  EXPECT_EQ(c.depth_head.intermediate_layer_idx, (std::vector<int>{4, 11, 17, 23}));
  EXPECT_EQ(c.depth_head.output_dim, 2);
  EXPECT_EQ(c.depth_head.activation, "exp");
  EXPECT_EQ(c.point_head.output_dim, 4);
  EXPECT_EQ(c.point_head.activation, "inv_log");
  EXPECT_FALSE(c.carve.enabled);
  EXPECT_EQ(c.keptLayers(), (std::vector<int>{4, 11, 17, 23}));
  EXPECT_EQ(c.validate(), "");
}

TEST(ModelConfig, ParsesTheFixtureConfig) {
  CARVE_REQUIRE_SHARED(path, "fixtures/vggt_tiny/config.json");
  const ModelConfig c = ModelConfig::fromFile(path.string());
  EXPECT_EQ(c.encoder.embed_dim, 64);
  EXPECT_EQ(c.encoder.depth, 2);
  EXPECT_EQ(c.aggregator.depth, 4);
  EXPECT_EQ(c.camera_head.dim_in, 128);
  EXPECT_EQ(c.camera_head.trunk_depth, 2);
  EXPECT_EQ(c.depth_head.features, 32);
  EXPECT_EQ(c.point_head.out_channels, (std::vector<int>{16, 32, 64, 64}));
  EXPECT_EQ(c.keptLayers(), (std::vector<int>{0, 1, 2, 3}));
}

TEST(ModelConfig, UnknownKeysNameTheKeyPathAndFile) {
  const std::string top = errorOf(R"({"img_szie": 518})");
  EXPECT_NE(top.find("img_szie"), std::string::npos) << top;
  EXPECT_NE(top.find("cfg.json"), std::string::npos) << top;
  const std::string nested = errorOf(R"({"encoder": {"depht": 3}})");
  EXPECT_NE(nested.find("encoder.depht"), std::string::npos) << nested;
}

TEST(ModelConfig, WrongTypesNameTheKeyAndTheValue) {
  const std::string e = errorOf(R"({"aggregator": {"depth": "24"}})");
  EXPECT_NE(e.find("aggregator.depth"), std::string::npos) << e;
  EXPECT_NE(e.find("integer"), std::string::npos) << e;
  EXPECT_NE(errorOf(R"({"depth_head": {"out_channels": [1, 2.5, 3, 4]}})")
                .find("depth_head.out_channels"),
            std::string::npos);
  EXPECT_NE(errorOf(R"({"encoder": 3})").find("encoder"), std::string::npos);
  EXPECT_NE(errorOf("{not json").find("invalid JSON"), std::string::npos);
}

TEST(ModelConfig, InconsistentValuesAreRejected) {
  EXPECT_NE(errorOf(R"({"encoder": {"embed_dim": 768}})").find("encoder.embed_dim"),
            std::string::npos);
  EXPECT_NE(errorOf(R"({"depth_head": {"intermediate_layer_idx": [4, 11, 17, 24]}})")
                .find("intermediate_layer_idx"),
            std::string::npos);
  EXPECT_NE(errorOf(R"({"point_head": {"activation": "tanh"}})").find("tanh"), std::string::npos);
  EXPECT_NE(errorOf(R"({"camera_head": {"dim_in": 1024}})").find("camera_head.dim_in"),
            std::string::npos);
  EXPECT_NE(errorOf(R"({"carve": {"enabled": true}})").find("carve.enabled"), std::string::npos);
}

TEST(ModelConfig, CarveSection) {
  const ModelConfig c = ModelConfig::fromJson(
      R"({"architecture": "carve", "carve": {"fusion_blocks": 3, "num_heads": 8, "gate_init": 0.5}})");
  EXPECT_TRUE(c.carve.enabled);
  EXPECT_EQ(c.carve.highres_scale, 2);
  EXPECT_EQ(c.carve.fusion_blocks, 3);
  EXPECT_EQ(c.carve.num_heads, 8);
  EXPECT_DOUBLE_EQ(c.carve.gate_init, 0.5);
  EXPECT_TRUE(ModelConfig::named("carve-1b").carve.enabled);
  EXPECT_FALSE(ModelConfig::named("vggt-1b").carve.enabled);
  EXPECT_THROW(ModelConfig::named("vggt-2b"), Error);
}

}  // namespace
}  // namespace carve::engine
