#include "carve_ros/core/engine/safetensors.h"

#include <gtest/gtest.h>

#include <cstdint>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <string>

#include "carve_ros/core/common/error.h"
#include "test_support.h"

namespace carve::engine {
namespace {

namespace fs = std::filesystem;

// Writes `header` (JSON text) and `data` as a safetensors file, with `length` overriding the
// header length field when given.
fs::path writeRaw(const std::string& file_name, const std::string& header, const std::string& data,
                  std::int64_t length = -1) {
  const fs::path path = fs::temp_directory_path() / ("carve_st_" + file_name);
  std::ofstream out(path, std::ios::binary);
  std::uint64_t n = length < 0 ? header.size() : static_cast<std::uint64_t>(length);
  for (int i = 0; i < 8; ++i) out.put(static_cast<char>((n >> (8 * i)) & 0xff));
  out << header << data;
  return path;
}

// Expects SafetensorsFile::open(path) to throw a carve::Error whose message holds every needle.
void expectOpenError(const fs::path& path, std::initializer_list<std::string> needles) {
  try {
    SafetensorsFile::open(path.string());
    FAIL() << "expected an error opening " << path;
  } catch (const Error& e) {
    const std::string message = e.what();
    EXPECT_NE(message.find(path.string()), std::string::npos) << message;
    for (const auto& needle : needles) {
      EXPECT_NE(message.find(needle), std::string::npos)
          << "'" << needle << "' not in: " << message;
    }
  }
}

std::string floats(int n) { return std::string(static_cast<std::size_t>(n) * 4, '\0'); }

TEST(Safetensors, ReadsValidFile) {
  float values[6] = {1, 2, 3, 4, 5, 6};
  std::string data(reinterpret_cast<const char*>(values), sizeof(values));
  data += std::string(4, '\0');  // a BF16 [2]
  const auto path = writeRaw(
      "valid.safetensors",
      R"({"__metadata__":{"format":"pt"},"b":{"dtype":"BF16","shape":[2],"data_offsets":[24,28]},)"
      R"("a":{"dtype":"F32","shape":[2,3],"data_offsets":[0,24]}})",
      data);
  const auto file = SafetensorsFile::open(path.string());
  ASSERT_EQ(file.names(), (std::vector<std::string>{"a", "b"}));  // file order
  const TensorView& a = file.tensor("a");
  EXPECT_EQ(a.dtype, DType::kF32);
  EXPECT_EQ(a.shape, (std::vector<std::int64_t>{2, 3}));
  EXPECT_EQ(a.numel(), 6);
  EXPECT_EQ(a.nbytes, 24u);
  EXPECT_EQ(static_cast<const float*>(a.data)[5], 6.0f);
  EXPECT_EQ(file.tensor("b").dtype, DType::kBF16);
  EXPECT_TRUE(file.contains("b"));
  EXPECT_FALSE(file.contains("c"));
  EXPECT_EQ(file.metadata().at("format"), "pt");
  EXPECT_STREQ(dtypeName(DType::kBF16), "BF16");
}

TEST(Safetensors, ScalarAndEmptyTensors) {
  const auto path = writeRaw("scalar.safetensors",
                             R"({"s":{"dtype":"F32","shape":[],"data_offsets":[0,4]},)"
                             R"("e":{"dtype":"F16","shape":[0,3],"data_offsets":[4,4]}})",
                             floats(1));
  const auto file = SafetensorsFile::open(path.string());
  EXPECT_EQ(file.tensor("s").numel(), 1);
  EXPECT_EQ(file.tensor("e").numel(), 0);
}

TEST(Safetensors, MissingTensorLookupNamesFileAndTensor) {
  const auto path = writeRaw(
      "lookup.safetensors", R"({"a":{"dtype":"F32","shape":[1],"data_offsets":[0,4]}})", floats(1));
  const auto file = SafetensorsFile::open(path.string());
  try {
    file.tensor("nope");
    FAIL();
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("'nope'"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find(path.string()), std::string::npos) << e.what();
  }
}

TEST(Safetensors, MissingFile) {
  expectOpenError(fs::temp_directory_path() / "carve_st_does_not_exist.safetensors",
                  {"cannot open"});
}

TEST(Safetensors, TruncatedBelowEightBytes) {
  const fs::path path = fs::temp_directory_path() / "carve_st_tiny.safetensors";
  std::ofstream(path, std::ios::binary) << "abc";
  expectOpenError(path, {"3 bytes", "at least 8"});
}

TEST(Safetensors, HeaderLengthPastEndOfFile) {
  expectOpenError(writeRaw("oversize.safetensors", "{}", "", 1000), {"header length 1000"});
}

TEST(Safetensors, AbsurdHeaderLength) {
  expectOpenError(writeRaw("absurd.safetensors", "{}", "", std::int64_t{1} << 40), {"absurd"});
}

TEST(Safetensors, HeaderNotJson) {
  expectOpenError(writeRaw("notjson.safetensors", "{not json", ""), {"not valid JSON"});
  expectOpenError(writeRaw("array.safetensors", "[1,2]", ""), {"JSON object"});
}

TEST(Safetensors, UnsupportedDtypeNamesTensorAndDtype) {
  expectOpenError(
      writeRaw("dtype.safetensors", R"({"ids":{"dtype":"I64","shape":[1],"data_offsets":[0,8]}})",
               floats(2)),
      {"'ids'", "I64", "F32, F16 or BF16"});
}

TEST(Safetensors, BadShape) {
  expectOpenError(writeRaw("negshape.safetensors",
                           R"({"w":{"dtype":"F32","shape":[-1],"data_offsets":[0,4]}})", floats(1)),
                  {"'w'", "shape", "-1"});
  expectOpenError(
      writeRaw("noshape.safetensors", R"({"w":{"dtype":"F32","data_offsets":[0,4]}})", floats(1)),
      {"'w'", "missing 'shape'"});
}

TEST(Safetensors, OffsetsOutsideData) {
  expectOpenError(writeRaw("outside.safetensors",
                           R"({"w":{"dtype":"F32","shape":[4],"data_offsets":[0,16]}})", floats(2)),
                  {"'w'", "[0, 16]", "data section of 8 bytes"});
  expectOpenError(writeRaw("reversed.safetensors",
                           R"({"w":{"dtype":"F32","shape":[0],"data_offsets":[8,4]}})", floats(2)),
                  {"'w'", "begin after end"});
}

TEST(Safetensors, SizeShapeMismatch) {
  expectOpenError(
      writeRaw("mismatch.safetensors",
               R"({"w":{"dtype":"F32","shape":[2,3],"data_offsets":[0,16]}})", floats(4)),
      {"'w'", "[2,3]", "needs 24 bytes", "span 16 bytes"});
}

TEST(Safetensors, OverlappingTensors) {
  expectOpenError(writeRaw("overlap.safetensors",
                           R"({"a":{"dtype":"F32","shape":[3],"data_offsets":[0,12]},)"
                           R"("b":{"dtype":"F32","shape":[2],"data_offsets":[8,16]}})",
                           floats(4)),
                  {"'b'", "overlaps tensor 'a'"});
}

TEST(Safetensors, BadMetadata) {
  expectOpenError(writeRaw("meta.safetensors", R"({"__metadata__":{"k":3}})", ""),
                  {"__metadata__", "'k'"});
}

TEST(Safetensors, ReleaseDropsResidentPagesAndKeepsTheData) {
  constexpr int kCount = 2 << 20;  // two F32 tensors of 8 MB each
  std::string data(static_cast<std::size_t>(kCount) * 8, '\0');
  auto* values = reinterpret_cast<float*>(data.data());
  for (int i = 0; i < 2 * kCount; ++i) values[i] = static_cast<float>(i % 1000);
  const std::string n = std::to_string(kCount), bytes = std::to_string(kCount * 4);
  const auto path =
      writeRaw("release.safetensors",
               R"({"a":{"dtype":"F32","shape":[)" + n + R"(],"data_offsets":[0,)" + bytes +
                   R"(]},"b":{"dtype":"F32","shape":[)" + n + R"(],"data_offsets":[)" + bytes +
                   "," + std::to_string(kCount * 8) + "]}}",
               data);
  const auto file = SafetensorsFile::open(path.string());
  const auto sum = [&](const TensorView& view) {
    double total = 0;
    for (int i = 0; i < kCount; ++i) total += static_cast<const float*>(view.data)[i];
    return total;
  };
  const double sum_a = sum(file.tensor("a")), sum_b = sum(file.tensor("b"));
  const std::size_t tensor_bytes = static_cast<std::size_t>(kCount) * 4;
  ASSERT_GE(file.residentBytes(), 2 * tensor_bytes);  // both read: the whole mapping resident

  file.release(file.tensor("a"));
  const std::size_t after_a = file.residentBytes();
  EXPECT_LE(after_a, tensor_bytes + (64u << 10));  // only b (and the header page) left
  // b was not dropped (where the file is mapped in 2 MB huge pages, the one that straddles a and
  // b goes with a).
  EXPECT_GE(after_a, tensor_bytes - (2u << 20) - (64u << 10));
  file.release(file.tensor("b"));
  EXPECT_LE(file.residentBytes(), 64u << 10);

  // The bytes stay valid: reading again faults them back in from the file.
  EXPECT_EQ(sum(file.tensor("a")), sum_a);
  EXPECT_EQ(sum(file.tensor("b")), sum_b);
  EXPECT_GE(file.residentBytes(), 2 * tensor_bytes);
  fs::remove(path);  // 16 MB; the mapping keeps the open file alive
}

TEST(Safetensors, ReleaseOfAnotherFilesViewNamesTheTensor) {
  const auto path =
      writeRaw("release_other.safetensors",
               R"({"a":{"dtype":"F32","shape":[1],"data_offsets":[0,4]}})", floats(1));
  const auto file = SafetensorsFile::open(path.string());
  float elsewhere[4] = {};
  TensorView foreign;
  foreign.name = "foreign";
  foreign.data = elsewhere;
  foreign.nbytes = sizeof(elsewhere);
  try {
    file.release(foreign);
    FAIL() << "expected an error";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("'foreign'"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find(path.string()), std::string::npos) << e.what();
  }
  file.release(file.tensor("a"));  // its own views are fine
  EXPECT_EQ(static_cast<const float*>(file.tensor("a").data)[0], 0.0f);
}

TEST(Safetensors, OpensFixture) {
  CARVE_REQUIRE_SHARED(dir, "fixtures/vggt_tiny");
  const auto file = SafetensorsFile::open((dir / "inputs.safetensors").string());
  const TensorView& images = file.tensor("images");
  EXPECT_EQ(images.shape, (std::vector<std::int64_t>{3, 3, 392, 518}));
}

}  // namespace
}  // namespace carve::engine
