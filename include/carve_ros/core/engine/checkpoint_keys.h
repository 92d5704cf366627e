#pragma once

#include <string>
#include <vector>

namespace carve::engine {

// State-dict key names the network adds to VGGT's (CARVE's high-resolution branch, DESIGN.md
// 2.4). VGGT's own keys are the reference's module paths and need no table: the C++ modules are
// registered under the same names. A CARVE checkpoint released under other names loads through
// a key mapping (weights.h) onto these.
//
// For each fusion block N in [0, carve.fusion_blocks), C = aggregator.embed_dim:
//   aggregator.highres_fusion.N.norm_q.weight   [C]     LayerNorm of the low-res queries
//   aggregator.highres_fusion.N.norm_q.bias     [C]
//   aggregator.highres_fusion.N.norm_kv.weight  [C]     LayerNorm of the high-res keys/values
//   aggregator.highres_fusion.N.norm_kv.bias    [C]
//   aggregator.highres_fusion.N.q.weight        [C,C]   query projection
//   aggregator.highres_fusion.N.q.bias          [C]
//   aggregator.highres_fusion.N.kv.weight       [2C,C]  key and value projections (k rows first)
//   aggregator.highres_fusion.N.kv.bias         [2C]
//   aggregator.highres_fusion.N.proj.weight     [C,C]   output projection
//   aggregator.highres_fusion.N.proj.bias       [C]
//   aggregator.highres_fusion.N.gate            [1]     the residual gate beta (0 = identity)
// The heads add no keys: they reuse the DPT weights and only change the output size.
// The reference's track head ("track_head.*") is not part of this network; loaders skip it.

inline constexpr const char* kHighresFusionPrefix = "aggregator.highres_fusion.";
inline constexpr const char* kTrackHeadPrefix = "track_head.";

// Every CARVE-only key for `fusion_blocks` blocks, in the order above.
inline std::vector<std::string> carveKeys(int fusion_blocks) {
  static const char* const kSuffixes[] = {
      "norm_q.weight", "norm_q.bias", "norm_kv.weight", "norm_kv.bias", "q.weight", "q.bias",
      "kv.weight",     "kv.bias",     "proj.weight",    "proj.bias",    "gate"};
  std::vector<std::string> keys;
  for (int n = 0; n < fusion_blocks; ++n) {
    for (const char* suffix : kSuffixes) {
      keys.push_back(std::string(kHighresFusionPrefix) + std::to_string(n) + "." + suffix);
    }
  }
  return keys;
}

}  // namespace carve::engine
