#include "carve_ros/core/engine/weights.h"

#include <gtest/gtest.h>
#include <torch/torch.h>

#include <filesystem>
#include <fstream>
#include <string>

#include "carve_ros/core/common/error.h"
#include "carve_ros/core/engine/safetensors_writer.h"

namespace carve::engine {
namespace {

namespace fs = std::filesystem;

// Parameters "head.weight" [3,4], "head.bias" [3], buffer "scale" [2].
struct TinyImpl : torch::nn::Module {
  TinyImpl() {
    head = register_module("head", torch::nn::Linear(4, 3));
    scale = register_buffer("scale", torch::zeros({2}));
  }
  torch::nn::Linear head{nullptr};
  torch::Tensor scale;
};
TORCH_MODULE(Tiny);

fs::path writeFile(const std::string& name, const std::vector<NamedTensor>& tensors,
                   at::ScalarType dtype = at::kFloat) {
  const fs::path path = fs::temp_directory_path() / ("carve_weights_" + name);
  writeSafetensors(path.string(), tensors, dtype);
  return path;
}

std::string loadError(Tiny& model, const fs::path& path, const KeyMapping& mapping = {}) {
  const auto file = SafetensorsFile::open(path.string());
  try {
    loadWeights(*model, file, mapping);
  } catch (const Error& e) {
    return e.what();
  }
  ADD_FAILURE() << "expected loadWeights to throw";
  return {};
}

TEST(Weights, LoadsAndConvertsDtype) {
  const auto w = torch::arange(12, torch::kFloat).reshape({3, 4});
  const auto path = writeFile("ok.safetensors",
                              {{"head.weight", w},
                               {"head.bias", torch::ones({3})},
                               {"scale", torch::full({2}, 0.5)},
                               {"track_head.x", torch::ones({7})},
                               {"track_head.y", torch::ones({1})}},
                              at::kBFloat16);
  Tiny model;
  const auto file = SafetensorsFile::open(path.string());
  const LoadReport report = loadWeights(*model, file);
  EXPECT_EQ(report.loaded, 3u);
  ASSERT_EQ(report.ignored.size(), 1u);
  EXPECT_EQ(report.ignored[0].first, "track_head.");
  EXPECT_EQ(report.ignored[0].second, 2u);
  EXPECT_NE(report.summary().find("ignored 2 track_head.* tensors"), std::string::npos)
      << report.summary();
  EXPECT_TRUE(torch::equal(model->head->weight, w));  // small integers are exact in bf16
  EXPECT_EQ(model->head->weight.dtype(), torch::kFloat);
  EXPECT_FLOAT_EQ(model->scale[1].item<float>(), 0.5f);
}

TEST(Weights, ListsMissingUnexpectedAndMisshapenKeysAtOnce) {
  const auto path = writeFile("bad.safetensors", {{"head.weight", torch::zeros({4, 3})},
                                                  {"head.extra", torch::zeros({1})},
                                                  {"other", torch::zeros({1})}});
  Tiny model;
  const std::string message = loadError(model, path);
  EXPECT_NE(message.find(path.string()), std::string::npos) << message;
  EXPECT_NE(message.find("missing from the checkpoint:\n    head.bias"), std::string::npos)
      << message;
  EXPECT_NE(message.find("2 unexpected"), std::string::npos) << message;
  EXPECT_NE(message.find("head.extra"), std::string::npos) << message;
  EXPECT_NE(message.find("other"), std::string::npos) << message;
  EXPECT_NE(message.find("head.weight: checkpoint [4,3] vs model [3,4]"), std::string::npos)
      << message;
  // Nothing was copied.
  EXPECT_FALSE(torch::equal(model->head->weight, torch::zeros({3, 4})));
}

TEST(Weights, CapsLongLists) {
  std::vector<NamedTensor> tensors = {{"head.weight", torch::zeros({3, 4})},
                                      {"head.bias", torch::zeros({3})}};
  for (int i = 0; i < 30; ++i) tensors.push_back({"junk." + std::to_string(i), torch::zeros({1})});
  Tiny model;
  const std::string message = loadError(model, writeFile("many.safetensors", tensors));
  EXPECT_NE(message.find("30 unexpected"), std::string::npos) << message;
  EXPECT_NE(message.find("... and 10 more"), std::string::npos) << message;
}

TEST(Weights, MissingBufferIsReportedNotFatal) {
  const auto path = writeFile("nobuf.safetensors", {{"head.weight", torch::zeros({3, 4})},
                                                    {"head.bias", torch::zeros({3})}});
  Tiny model;
  const auto report = loadWeights(*model, SafetensorsFile::open(path.string()));
  EXPECT_EQ(report.missing_buffers, std::vector<std::string>{"scale"});
}

TEST(Weights, KeyMappingRenamesAndIgnores) {
  const fs::path mapping_path = fs::temp_directory_path() / "carve_weights_mapping.json";
  std::ofstream(mapping_path)
      << R"({"rename": {"model.fc.": "head.", "model.": "", "buf": "scale"},)"
      << R"( "ignore": ["aux."]})";
  const KeyMapping mapping = KeyMapping::fromJsonFile(mapping_path.string());
  EXPECT_EQ(mapping.apply("model.fc.weight"), "head.weight");  // longest prefix wins
  EXPECT_EQ(mapping.apply("model.x"), "x");
  EXPECT_EQ(mapping.apply("unrelated"), "unrelated");
  const auto path = writeFile("renamed.safetensors", {{"model.fc.weight", torch::ones({3, 4})},
                                                      {"model.fc.bias", torch::ones({3})},
                                                      {"buf", torch::ones({2})},
                                                      {"aux.a", torch::ones({2})},
                                                      {"track_head.t", torch::ones({2})}});
  Tiny model;
  const auto report = loadWeights(*model, SafetensorsFile::open(path.string()), mapping);
  EXPECT_EQ(report.loaded, 3u);
  EXPECT_EQ(report.renamed, 3u);
  ASSERT_EQ(report.ignored.size(), 2u);
  EXPECT_TRUE(torch::equal(model->head->bias, torch::ones({3})));
  // An unexpected renamed key names both spellings.
  const auto bad = writeFile("renamed_bad.safetensors", {{"model.fc.weight", torch::ones({3, 4})},
                                                         {"model.fc.bias", torch::ones({3})},
                                                         {"model.fc.nope", torch::ones({1})}});
  EXPECT_NE(loadError(model, bad, mapping).find("model.fc.nope (as head.nope)"), std::string::npos);
}

TEST(Weights, KeyMappingFileErrors) {
  const fs::path path = fs::temp_directory_path() / "carve_weights_bad_mapping.json";
  std::ofstream(path) << R"({"renames": {}})";
  try {
    KeyMapping::fromJsonFile(path.string());
    FAIL();
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("renames"), std::string::npos) << e.what();
  }
  EXPECT_THROW(KeyMapping::fromJsonFile("/nonexistent/mapping.json"), Error);
}

// A checkpoint is not held twice: after loading, none of the file's pages stay resident.
TEST(Weights, LoadingReleasesTheFilesPages) {
  torch::nn::Linear model(1024, 2048);  // 8 MB of F32 weight
  const auto weight = torch::randn({2048, 1024});
  const auto bias = torch::randn({2048});
  const auto path = writeFile("release.safetensors", {{"weight", weight}, {"bias", bias}});
  const auto file = SafetensorsFile::open(path.string());
  const LoadReport report = loadWeights(*model, file);
  EXPECT_EQ(report.loaded, 2u);
  EXPECT_TRUE(torch::equal(model->weight, weight));
  EXPECT_TRUE(torch::equal(model->bias, bias));
  // Without the release the whole 8 MB would be resident here; the header page may stay.
  EXPECT_LE(file.residentBytes(), 64u << 10) << "of " << weight.numel() * 4 << " bytes";
  // The file's views still read correctly after the release.
  EXPECT_TRUE(torch::equal(toTensor(file.tensor("weight")), weight));
  fs::remove(path);  // 8 MB; the mapping keeps the open file alive
}

TEST(Weights, ToTensorIsZeroCopyAndRoundTrips) {
  const auto values = torch::randn({2, 5});
  const auto path = writeFile("roundtrip.safetensors", {{"v", values}, {"h", values}}, at::kHalf);
  const auto file = SafetensorsFile::open(path.string());
  const at::Tensor t = toTensor(file.tensor("v"));
  EXPECT_EQ(t.scalar_type(), at::kHalf);
  EXPECT_EQ(t.data_ptr(), file.tensor("v").data);
  EXPECT_TRUE(torch::allclose(t.to(torch::kFloat), values, 1e-3, 1e-3));
}

}  // namespace
}  // namespace carve::engine
