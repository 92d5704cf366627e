#pragma once

#include <gtest/gtest.h>

#include <filesystem>
#include <string>

#include <ATen/ATen.h>

#include "carve_ros/core/engine/safetensors.h"
#include "carve_ros/core/engine/vggt.h"
#include "carve_ros/core/engine/weights.h"

namespace carve::engine::test {

// The tiny parity fixture's model with its weights loaded (float32).
inline Vggt loadFixtureModel(const std::filesystem::path& dir, ModelConfig* config_out = nullptr) {
  const ModelConfig config = ModelConfig::fromFile((dir / "config.json").string());
  Vggt model(config);
  const SafetensorsFile weights = SafetensorsFile::open((dir / "weights.safetensors").string());
  loadWeights(*model, weights);
  if (config_out) *config_out = config;
  return model;
}

inline at::Tensor fixtureTensor(const std::filesystem::path& file, const std::string& name) {
  const SafetensorsFile f = SafetensorsFile::open(file.string());
  return toTensor(f.tensor(name)).clone();  // own the memory: the mapping closes with `f`
}

// Copies every parameter of `from` into the parameter of the same name in `to` (which may have
// more parameters). Returns how many were copied.
inline int copyParameters(torch::nn::Module& from, torch::nn::Module& to) {
  at::NoGradGuard no_grad;
  auto target = to.named_parameters();
  int copied = 0;
  for (const auto& item : from.named_parameters()) {
    if (const at::Tensor* dst = target.find(item.key())) {
      at::Tensor t = *dst;
      t.copy_(item.value());
      ++copied;
    }
  }
  return copied;
}

}  // namespace carve::engine::test
