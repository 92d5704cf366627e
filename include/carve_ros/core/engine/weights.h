#pragma once

#include <cstddef>
#include <string>
#include <utility>
#include <vector>

#include <ATen/core/Tensor.h>
#include <torch/nn/module.h>

#include "carve_ros/core/engine/safetensors.h"

namespace carve::engine {

// How checkpoint tensor names map onto the module's parameter names, for a released checkpoint
// whose names differ from ours. Optional JSON file:
//
//   {
//     "rename": {"ckpt.prefix.": "model.prefix.", "exact.ckpt.name": "exact.model.name"},
//     "ignore": ["track_head.", "some.other.prefix."]
//   }
//
// "rename": checkpoint-name prefix -> model-name prefix; the longest matching prefix wins and
// at most one rename applies to a name. "ignore": checkpoint-name prefixes that are skipped
// (matched before renaming); they are added to the default, "track_head." (VGGT's tracking head,
// which this engine does not build). Unknown top-level keys are an error.
struct KeyMapping {
  std::vector<std::pair<std::string, std::string>> rename;
  std::vector<std::string> ignore = {"track_head."};

  static KeyMapping fromJsonFile(const std::string& path);
  // The model name for a checkpoint name (unchanged when no rename prefix matches).
  std::string apply(const std::string& checkpoint_name) const;
  // The ignore prefix that `checkpoint_name` starts with, or empty.
  std::string ignoredBy(const std::string& checkpoint_name) const;
};

struct LoadReport {
  std::size_t loaded = 0;                                    // parameters + buffers copied
  std::vector<std::pair<std::string, std::size_t>> ignored;  // (prefix, count), in ignore order
  std::size_t renamed = 0;
  // Buffers of the module the file does not hold (e.g. constants the reference does not save);
  // they keep their initial value. Missing parameters are an error instead.
  std::vector<std::string> missing_buffers;
  std::string summary() const;  // "loaded 347 tensors; ignored 120 track_head.* tensors"
};

// Copies every tensor of `file` into `model`'s named_parameters() and named_buffers(), converting
// F16/BF16/F32 into each parameter's dtype and device. Strict: throws one carve::Error listing
// every missing parameter, unexpected checkpoint key and shape mismatch (each list capped at 20
// names plus a count). Nothing is half-loaded: the check happens before any copy. Copies tensor
// by tensor in file order and releases each tensor's file pages once copied
// (SafetensorsFile::release), so peak memory is the model plus about one tensor, not model + file.
LoadReport loadWeights(torch::nn::Module& model, const SafetensorsFile& file,
                       const KeyMapping& mapping = {});

// A CPU tensor viewing the mapped bytes without a copy (read-only memory: never write to it;
// the file must outlive the tensor). Copies only when the data is misaligned for its dtype.
at::Tensor toTensor(const TensorView& view);

}  // namespace carve::engine
