#include <gtest/gtest.h>

#include <map>
#include <set>
#include <string>
#include <vector>

#include "carve_ros/core/engine/checkpoint_keys.h"
#include "carve_ros/core/engine/safetensors.h"
#include "carve_ros/core/engine/vggt.h"
#include "test_support.h"

namespace carve::engine {
namespace {

std::map<std::string, std::vector<int64_t>> parameterShapes(torch::nn::Module& module) {
  std::map<std::string, std::vector<int64_t>> out;
  for (const auto& item : module.named_parameters()) out[item.key()] = item.value().sizes().vec();
  return out;
}

TEST(StateDictNames, EqualTheFixtureCheckpointKeysAndShapes) {
  CARVE_REQUIRE_SHARED(dir, "fixtures/vggt_tiny");
  const ModelConfig config = ModelConfig::fromFile((dir / "config.json").string());
  Vggt model(config);
  const auto ours = parameterShapes(*model);
  const SafetensorsFile file = SafetensorsFile::open((dir / "weights.safetensors").string());
  std::map<std::string, std::vector<int64_t>> theirs;
  for (const std::string& name : file.names()) theirs[name] = file.tensor(name).shape;
  std::vector<std::string> missing, unexpected, misshapen;
  for (const auto& [name, shape] : theirs) {
    auto it = ours.find(name);
    if (it == ours.end()) {
      missing.push_back(name);
    } else if (it->second != shape) {
      misshapen.push_back(name);
    }
  }
  for (const auto& [name, shape] : ours) {
    if (!theirs.count(name)) unexpected.push_back(name);
  }
  EXPECT_EQ(theirs.size(), 347u);
  EXPECT_TRUE(missing.empty()) << "checkpoint keys the model lacks, e.g. " << missing.front();
  EXPECT_TRUE(unexpected.empty()) << "model parameters the checkpoint lacks, e.g. "
                                  << unexpected.front();
  EXPECT_TRUE(misshapen.empty()) << "shape mismatch, e.g. " << misshapen.front();
  // Nothing but parameters: the ImageNet constants are not state (non-persistent in the reference).
  EXPECT_TRUE(model->named_buffers().is_empty());
}

TEST(StateDictNames, CarveAddsExactlyTheDocumentedKeys) {
  ModelConfig config = ModelConfig::fromJson(R"({
    "encoder": {"embed_dim": 32, "depth": 1, "num_heads": 2},
    "aggregator": {"embed_dim": 32, "depth": 2, "num_heads": 2},
    "camera_head": {"dim_in": 64, "trunk_depth": 1, "num_heads": 2},
    "depth_head": {"features": 16, "out_channels": [8, 8, 16, 16], "intermediate_layer_idx": [0, 1, 1, 1]},
    "point_head": {"features": 16, "out_channels": [8, 8, 16, 16], "intermediate_layer_idx": [0, 1, 1, 1]}})");
  Vggt vggt(config);
  config.architecture = "carve";
  config.carve.enabled = true;
  config.carve.num_heads = 2;
  Vggt carve(config);
  const auto base = parameterShapes(*vggt);
  const auto full = parameterShapes(*carve);
  std::set<std::string> extra;
  for (const auto& [name, shape] : full) {
    if (!base.count(name)) {
      extra.insert(name);
    } else {
      EXPECT_EQ(shape, base.at(name)) << name;
    }
  }
  const auto documented = carveKeys(config.carve.fusion_blocks);
  EXPECT_EQ(extra, std::set<std::string>(documented.begin(), documented.end()));
  EXPECT_EQ(full.size(), base.size() + documented.size());
  EXPECT_EQ(full.at("aggregator.highres_fusion.1.kv.weight"), (std::vector<int64_t>{64, 32}));
  EXPECT_EQ(full.at("aggregator.highres_fusion.0.gate"), (std::vector<int64_t>{1}));
}

}  // namespace
}  // namespace carve::engine
