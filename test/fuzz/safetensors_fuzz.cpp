// libFuzzer harness: any bytes as a .safetensors file into SafetensorsFile::open, then every
// accessor. An accepted file's tensors must lie inside the file, have the bytes their shape and
// dtype need, and be readable end to end (a view past the mapping faults).

#include <cstdint>
#include <string>

#include "carve_ros/core/engine/safetensors.h"
#include "fuzz_support.h"

namespace {
constexpr const char* kTarget = "safetensors";
}  // namespace

extern "C" int LLVMFuzzerInitialize(int*, char***) {
  carve::fuzz::silenceCoreLog();
  return 0;
}

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string& path = carve::fuzz::scratchFile(kTarget).write(data, size);
  carve::fuzz::expectOnlyCarveErrors(kTarget, [&] {
    const auto file = carve::engine::SafetensorsFile::open(path);
    std::uint64_t total = 0;
    volatile std::uint8_t sink = 0;
    for (const std::string& name : file.names()) {
      if (!file.contains(name)) carve::fuzz::violated(kTarget, "names() lists '" + name + "'");
      const carve::engine::TensorView& view = file.tensor(name);
      const std::size_t item = view.dtype == carve::engine::DType::kF32 ? 4 : 2;
      for (std::int64_t d : view.shape) {
        if (d < 0) carve::fuzz::violated(kTarget, "negative dimension in '" + name + "'");
      }
      if (static_cast<std::uint64_t>(view.numel()) * item != view.nbytes) {
        carve::fuzz::violated(kTarget, "'" + name + "' has " + std::to_string(view.nbytes) +
                                           " bytes for " + std::to_string(view.numel()) +
                                           " elements");
      }
      total += view.nbytes;
      const auto* bytes = static_cast<const std::uint8_t*>(view.data);
      if (view.nbytes > 0) sink = sink + bytes[0] + bytes[view.nbytes - 1];
    }
    // Overlaps are rejected, so the tensors fit in the data section together.
    if (total + 8 > size) {
      carve::fuzz::violated(kTarget, std::to_string(total) + " tensor bytes in a " +
                                         std::to_string(size) + "-byte file");
    }
    for (const auto& [key, value] : file.metadata()) sink = sink + key.size() + value.size();
    if (!file.contains("\x01"
                       "absent")) {
      bool threw = false;
      try {
        file.tensor(
            "\x01"
            "absent");
      } catch (const carve::Error&) {
        threw = true;
      }
      if (!threw) carve::fuzz::violated(kTarget, "tensor() of an absent name returned");
    }
  });
  return 0;
}
