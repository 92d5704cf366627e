// libFuzzer harness: any bytes as a key-mapping JSON file into KeyMapping::fromJsonFile, then
// apply() and ignoredBy() on names derived from the mapping itself.

#include <cstdint>
#include <string>
#include <utility>

#include "carve_ros/core/engine/weights.h"
#include "fuzz_support.h"

namespace {
constexpr const char* kTarget = "key_mapping";

bool startsWith(const std::string& s, const std::string& prefix) {
  return s.compare(0, prefix.size(), prefix) == 0;
}
}  // namespace

extern "C" int LLVMFuzzerInitialize(int*, char***) {
  carve::fuzz::silenceCoreLog();
  return 0;
}

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string& path = carve::fuzz::scratchFile(kTarget).write(data, size);
  carve::fuzz::expectOnlyCarveErrors(kTarget, [&] {
    const auto mapping = carve::engine::KeyMapping::fromJsonFile(path);
    // apply(): the longest matching rename prefix (the first of equal length) is replaced.
    for (const auto& rule : mapping.rename) {
      const std::string name = rule.first + "weight";
      const std::pair<std::string, std::string>* best = nullptr;
      for (const auto& other : mapping.rename) {
        if (startsWith(name, other.first) &&
            (best == nullptr || other.first.size() > best->first.size())) {
          best = &other;
        }
      }
      const std::string expected = best->second + name.substr(best->first.size());
      if (mapping.apply(name) != expected) {
        carve::fuzz::violated(kTarget, "apply('" + name + "') = '" + mapping.apply(name) +
                                           "', expected '" + expected + "'");
      }
    }
    for (const auto& prefix : mapping.ignore) {
      if (mapping.ignoredBy(prefix + "x").empty()) {
        carve::fuzz::violated(kTarget, "ignoredBy('" + prefix + "x') is empty");
      }
    }
    mapping.apply("aggregator.frame_blocks.0.attn.qkv.weight");
  });
  return 0;
}
