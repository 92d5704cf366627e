// libFuzzer harness: any text as a model config.json into ModelConfig::fromJson. An accepted
// config must validate, and every integer the file gives an int-typed key must fit in an int
// (else fromJson silently truncated it: review B15).

#include <climits>
#include <cstdint>
#include <set>
#include <string>

#include <nlohmann/json.hpp>

#include "carve_ros/core/engine/model_config.h"
#include "fuzz_support.h"

namespace {
constexpr const char* kTarget = "model_config";

// Keys read as double: any JSON number is fine there.
const std::set<std::string> kDoubleKeys = {"mlp_ratio", "rope_freq", "interpolate_offset",
                                           "gate_init"};

void checkIntegers(const nlohmann::json& value, const std::string& key) {
  if (value.is_object()) {
    for (auto it = value.begin(); it != value.end(); ++it) checkIntegers(it.value(), it.key());
  } else if (value.is_array()) {
    for (const auto& item : value) checkIntegers(item, key);
  } else if (value.is_number_integer() && !kDoubleKeys.count(key)) {
    const bool fits =
        value.is_number_unsigned()
            ? value.get<std::uint64_t>() <= static_cast<std::uint64_t>(INT_MAX)
            : value.get<std::int64_t>() >= INT_MIN && value.get<std::int64_t>() <= INT_MAX;
    if (!fits) {
      carve::fuzz::violated(kTarget, "accepted '" + key + "' = " + value.dump() +
                                         ", which does not fit the int it is read into");
    }
  }
}
}  // namespace

extern "C" int LLVMFuzzerInitialize(int*, char***) {
  carve::fuzz::silenceCoreLog();
  return 0;
}

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string text(reinterpret_cast<const char*>(data), size);
  carve::fuzz::expectOnlyCarveErrors(kTarget, [&] {
    const auto config = carve::engine::ModelConfig::fromJson(text, "fuzz.json");
    if (const std::string error = config.validate(); !error.empty()) {
      carve::fuzz::violated(kTarget, "fromJson returned a config that fails validate(): " + error);
    }
    const auto layers = config.keptLayers();
    if (layers.empty() || layers.back() != config.aggregator.depth - 1) {
      carve::fuzz::violated(kTarget, "keptLayers() lacks the last aggregator layer");
    }
    checkIntegers(nlohmann::json::parse(text), "");
  });
  return 0;
}
