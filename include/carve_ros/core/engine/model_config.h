#pragma once

#include <string>
#include <vector>

namespace carve::engine {

// Hyper-parameters of the VGGT / CARVE network, read from a checkpoint's config.json (schema of
// shared/fixtures/vggt_tiny/config.json). Every default is the VGGT-1B value, so a file only
// needs the keys that differ. Torch-free so that tools can inspect a config cheaply.

// DINOv2 ViT with registers, used as the aggregator's patch embedding.
struct EncoderConfig {
  int embed_dim = 1024;
  int depth = 24;
  int num_heads = 16;
  double mlp_ratio = 4.0;
  int num_register_tokens = 4;
  bool layerscale = true;  // LayerScale in every block (the reference passes init_values=1.0)
  bool interpolate_antialias = true;
  double interpolate_offset = 0.0;  // 0: resize pos_embed to the grid size; else scale_factor
};

struct AggregatorConfig {
  int embed_dim = 1024;
  int depth = 24;
  int num_heads = 16;
  double mlp_ratio = 4.0;
  int num_register_tokens = 4;
  bool qk_norm = true;
  double rope_freq = 100.0;  // <= 0 disables the 2D RoPE
  std::vector<std::string> aa_order = {"frame", "global"};
  int aa_block_size = 1;
};

struct CameraHeadConfig {
  int dim_in = 2048;
  int trunk_depth = 4;
  int num_heads = 16;
  double mlp_ratio = 4.0;
  int iterations = 4;
  std::string pose_encoding = "absT_quaR_FoV";
};

struct DptHeadConfig {
  int features = 256;
  std::vector<int> out_channels = {256, 512, 1024, 1024};
  std::vector<int> intermediate_layer_idx = {4, 11, 17, 23};
  int output_dim = 2;
  std::string activation = "exp";         // exp | inv_log | linear | relu | sigmoid | norm_exp
  std::string conf_activation = "expp1";  // expp1 | expp0 | sigmoid
};

// CARVE's high-resolution branch (DESIGN.md section 2.4). Ours: not part of the VGGT schema.
struct CarveConfig {
  bool enabled = false;
  int highres_scale = 2;   // the high-res image is this many times the low-res one per side
  int fusion_blocks = 2;   // frame-wise cross-attention blocks before the aggregator
  int num_heads = 16;      // heads of the fusion cross-attention
  double gate_init = 0.0;  // initial value of each fusion gate (0: a fresh CARVE == VGGT)
};

struct ModelConfig {
  std::string architecture = "vggt";  // "vggt" or "carve"
  int img_size = 518;
  int patch_size = 14;
  EncoderConfig encoder;
  AggregatorConfig aggregator;
  CameraHeadConfig camera_head;
  DptHeadConfig depth_head;  // output_dim 2, exp
  DptHeadConfig point_head = pointHeadDefaults();
  CarveConfig carve;

  static DptHeadConfig pointHeadDefaults();  // output_dim 4, inv_log

  // Empty when consistent; otherwise the first problem, naming the key.
  std::string validate() const;

  // Layers of the aggregator any head reads (DPT indices and the last layer), ascending.
  std::vector<int> keptLayers() const;

  // Parses JSON text. Unknown keys, wrong types and invalid values throw carve::Error naming the
  // key path (e.g. "encoder.depth") and `source` (the file name, for messages).
  static ModelConfig fromJson(const std::string& text, const std::string& source = "<json>");
  static ModelConfig fromFile(const std::string& path);

  // Named architectures: "vggt-1b" (the released VGGT-1B), "carve-1b" (VGGT-1B + CARVE branch).
  static ModelConfig named(const std::string& name);
};

}  // namespace carve::engine
