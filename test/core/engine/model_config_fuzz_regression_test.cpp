// Inputs the libFuzzer harness test/fuzz/model_config_fuzz.cpp found (scripts/fuzz
// model_config), replayed in the normal suite. The contract: ModelConfig::fromJson accepts a
// config or throws carve::Error naming the source; no other exception escapes.

#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <typeinfo>

#include <gtest/gtest.h>

#include "carve_ros/core/common/error.h"
#include "carve_ros/core/engine/model_config.h"

namespace carve::engine {
namespace {

// "" when fromJson accepted the text or threw carve::Error naming `source`, else what escaped.
std::string escapedFrom(const std::string& text, const std::string& source) {
  try {
    ModelConfig::fromJson(text, source);
  } catch (const carve::Error& e) {
    if (std::string(e.what()).find(source) == std::string::npos) {
      return std::string("carve::Error without the source name: ") + e.what();
    }
  } catch (const std::exception& e) {
    return std::string(typeid(e).name()) + ": " + e.what();
  }
  return "";
}

// nlohmann::json reports a number beyond the range of double as out_of_range (406), not as a
// parse_error, so it escaped fromJson's catch of parse errors (found by the fuzzer in 5 s).
TEST(ModelConfigFuzzRegression, NumberBeyondDoubleRangeIsACarveError) {
  for (const char* text : {"1e400", "{\"encoder\": {\"mlp_ratio\": 1e400}}",
                           "{\"img_size\": -1e400}", "20e2147483648"}) {
    EXPECT_THROW(ModelConfig::fromJson(text, "overflow.json"), carve::Error) << text;
    EXPECT_EQ(escapedFrom(text, "overflow.json"), "") << text;
  }
}

TEST(ModelConfigFuzzRegression, EverySavedFuzzerInputIsAcceptedOrACarveError) {
  const std::filesystem::path dir =
      std::filesystem::path(CARVE_SOURCE_DIR) / "test/fuzz/regressions/model_config";
  ASSERT_TRUE(std::filesystem::is_directory(dir)) << dir;
  int inputs = 0;
  for (const auto& entry : std::filesystem::directory_iterator(dir)) {
    std::ifstream in(entry.path(), std::ios::binary);
    std::stringstream text;
    text << in.rdbuf();
    EXPECT_EQ(escapedFrom(text.str(), entry.path().filename().string()), "") << entry.path();
    ++inputs;
  }
  EXPECT_GT(inputs, 0);
}

}  // namespace
}  // namespace carve::engine
