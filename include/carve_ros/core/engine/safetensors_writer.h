#pragma once

#include <map>
#include <string>
#include <vector>

#include <ATen/core/Tensor.h>

namespace carve::engine {

struct NamedTensor {
  std::string name;
  at::Tensor tensor;
};

// Writes `tensors` (any device, dtype and layout) as a safetensors file, each converted to
// `dtype` (kFloat, kHalf or kBFloat16), in the order given. Throws carve::Error on a duplicate or
// empty name, an unsupported dtype or an I/O failure.
void writeSafetensors(const std::string& path, const std::vector<NamedTensor>& tensors,
                      at::ScalarType dtype = at::kFloat,
                      const std::map<std::string, std::string>& metadata = {});

}  // namespace carve::engine
