#include "carve_ros/core/engine/model_config.h"

#include <algorithm>
#include <cstdint>
#include <fstream>
#include <functional>
#include <limits>
#include <map>
#include <set>
#include <sstream>

#include <nlohmann/json.hpp>

#include "carve_ros/core/common/error.h"

namespace carve::engine {
namespace {

using nlohmann::json;

// Reads one JSON object section strictly: every key must be claimed by a reader, and every value
// must have the expected type. Messages name the key path and the source file.
class SectionReader {
 public:
  SectionReader(const json& object, std::string path, const std::string& source)
      : object_(object), path_(std::move(path)), source_(source) {
    if (!object_.is_object()) fail(path_.empty() ? "<root>" : path_, "an object", object_);
  }

  void read(const std::string& key, int& value) {
    if (const json* v = find(key)) value = toInt(keyPath(key), *v, *v, "an integer");
  }
  void read(const std::string& key, double& value) {
    if (const json* v = find(key)) {
      if (!v->is_number()) fail(keyPath(key), "a number", *v);
      value = v->get<double>();
    }
  }
  void read(const std::string& key, bool& value) {
    if (const json* v = find(key)) {
      if (!v->is_boolean()) fail(keyPath(key), "a boolean", *v);
      value = v->get<bool>();
    }
  }
  void read(const std::string& key, std::string& value) {
    if (const json* v = find(key)) {
      if (!v->is_string()) fail(keyPath(key), "a string", *v);
      value = v->get<std::string>();
    }
  }
  void read(const std::string& key, std::vector<int>& value) {
    if (const json* v = find(key)) {
      if (!v->is_array()) fail(keyPath(key), "an array of integers", *v);
      std::vector<int> out;
      for (const json& item : *v)
        out.push_back(toInt(keyPath(key), item, *v, "an array of integers"));
      value = out;
    }
  }
  void read(const std::string& key, std::vector<std::string>& value) {
    if (const json* v = find(key)) {
      if (!v->is_array()) fail(keyPath(key), "an array of strings", *v);
      std::vector<std::string> out;
      for (const json& item : *v) {
        if (!item.is_string()) fail(keyPath(key), "an array of strings", *v);
        out.push_back(item.get<std::string>());
      }
      value = out;
    }
  }
  // A nested section; absent means all defaults.
  void section(const std::string& key, const std::function<void(SectionReader&)>& body) {
    if (const json* v = find(key)) {
      SectionReader nested(*v, keyPath(key), source_);
      body(nested);
      nested.finish();
    }
  }
  bool has(const std::string& key) const { return object_.contains(key); }

  // Throws on the first key nobody read.
  void finish() const {
    for (auto it = object_.begin(); it != object_.end(); ++it) {
      if (!claimed_.count(it.key())) {
        throw Error("model config " + source_ + ": unknown key '" + keyPath(it.key()) + "'");
      }
    }
  }

 private:
  const json* find(const std::string& key) {
    claimed_.insert(key);
    auto it = object_.find(key);
    return it == object_.end() ? nullptr : &*it;
  }
  // A JSON integer that fits an int: get<int>() would silently truncate 4294967297 to 1.
  int toInt(const std::string& key_path, const json& item, const json& whole,
            const std::string& expected) const {
    if (!item.is_number_integer()) fail(key_path, expected, whole);
    const bool fits = item.is_number_unsigned()
                          ? item.get<std::uint64_t>() <= std::numeric_limits<int>::max()
                          : item.get<std::int64_t>() >= std::numeric_limits<int>::min() &&
                                item.get<std::int64_t>() <= std::numeric_limits<int>::max();
    if (!fits) fail(key_path, expected + " within the range of int", whole);
    return static_cast<int>(item.get<std::int64_t>());
  }
  std::string keyPath(const std::string& key) const {
    return path_.empty() ? key : path_ + "." + key;
  }
  [[noreturn]] void fail(const std::string& key_path, const std::string& expected,
                         const json& got) const {
    throw Error("model config " + source_ + ": key '" + key_path + "' must be " + expected +
                ", got " + std::string(got.type_name()) + " " + got.dump());
  }

  const json& object_;
  std::string path_;
  const std::string& source_;
  std::set<std::string> claimed_;
};

void readDpt(SectionReader& r, DptHeadConfig& c) {
  r.read("features", c.features);
  r.read("out_channels", c.out_channels);
  r.read("intermediate_layer_idx", c.intermediate_layer_idx);
  r.read("output_dim", c.output_dim);
  r.read("activation", c.activation);
  r.read("conf_activation", c.conf_activation);
}

std::string checkDpt(const std::string& name, const DptHeadConfig& c, int depth) {
  static const std::set<std::string> kActivations = {"exp",     "inv_log",  "linear", "relu",
                                                     "sigmoid", "norm_exp", "norm",   "xy_inv_log"};
  static const std::set<std::string> kConfActivations = {"expp1", "expp0", "sigmoid"};
  if (c.features <= 0 || c.features % 2 != 0) return name + ".features must be positive and even";
  if (c.out_channels.size() != 4) return name + ".out_channels must have 4 entries";
  for (int oc : c.out_channels) {
    if (oc <= 0) return name + ".out_channels must be positive";
  }
  if (c.intermediate_layer_idx.size() != 4)
    return name + ".intermediate_layer_idx must have 4 entries";
  for (int idx : c.intermediate_layer_idx) {
    if (idx < 0 || idx >= depth) {
      return name + ".intermediate_layer_idx entry " + std::to_string(idx) +
             " is outside [0, aggregator.depth=" + std::to_string(depth) + ")";
    }
  }
  if (c.output_dim < 2) return name + ".output_dim must be >= 2 (values + confidence)";
  if (!kActivations.count(c.activation))
    return name + ".activation '" + c.activation + "' is unknown";
  if (!kConfActivations.count(c.conf_activation)) {
    return name + ".conf_activation '" + c.conf_activation + "' is unknown (expp1|expp0|sigmoid)";
  }
  return "";
}

}  // namespace

DptHeadConfig ModelConfig::pointHeadDefaults() {
  DptHeadConfig c;
  c.output_dim = 4;
  c.activation = "inv_log";
  return c;
}

std::vector<int> ModelConfig::keptLayers() const {
  std::set<int> layers(depth_head.intermediate_layer_idx.begin(),
                       depth_head.intermediate_layer_idx.end());
  layers.insert(point_head.intermediate_layer_idx.begin(), point_head.intermediate_layer_idx.end());
  layers.insert(aggregator.depth - 1);  // the camera head reads the last layer
  return {layers.begin(), layers.end()};
}

std::string ModelConfig::validate() const {
  // Upper bounds far above any VGGT/CARVE checkpoint (VGGT-1B: 1024 wide, 24 deep, 16 heads), so
  // that a corrupted config.json fails here by name instead of as a giant allocation later.
  const std::pair<const char*, int> kSizes[] = {{"img_size", img_size},
                                                {"encoder.embed_dim", encoder.embed_dim},
                                                {"aggregator.embed_dim", aggregator.embed_dim},
                                                {"camera_head.dim_in", camera_head.dim_in},
                                                {"depth_head.features", depth_head.features},
                                                {"point_head.features", point_head.features}};
  for (const auto& [name, value] : kSizes) {
    if (value > 16384) return std::string(name) + " = " + std::to_string(value) + " is above 16384";
  }
  const std::pair<const char*, int> kCounts[] = {
      {"patch_size", patch_size},
      {"encoder.depth", encoder.depth},
      {"encoder.num_heads", encoder.num_heads},
      {"encoder.num_register_tokens", encoder.num_register_tokens},
      {"aggregator.depth", aggregator.depth},
      {"aggregator.num_heads", aggregator.num_heads},
      {"aggregator.num_register_tokens", aggregator.num_register_tokens},
      {"aggregator.aa_block_size", aggregator.aa_block_size},
      {"camera_head.trunk_depth", camera_head.trunk_depth},
      {"camera_head.num_heads", camera_head.num_heads},
      {"camera_head.iterations", camera_head.iterations},
      {"depth_head.output_dim", depth_head.output_dim},
      {"point_head.output_dim", point_head.output_dim},
      {"carve.highres_scale", carve.highres_scale},
      {"carve.fusion_blocks", carve.fusion_blocks},
      {"carve.num_heads", carve.num_heads}};
  for (const auto& [name, value] : kCounts) {
    if (value > 1024) return std::string(name) + " = " + std::to_string(value) + " is above 1024";
  }
  for (const auto* head : {&depth_head, &point_head}) {
    for (int oc : head->out_channels) {
      if (oc > 16384) {
        return std::string(head == &depth_head ? "depth_head" : "point_head") +
               ".out_channels entry " + std::to_string(oc) + " is above 16384";
      }
    }
  }
  const std::pair<const char*, double> kRatios[] = {
      {"encoder.mlp_ratio", encoder.mlp_ratio},
      {"aggregator.mlp_ratio", aggregator.mlp_ratio},
      {"camera_head.mlp_ratio", camera_head.mlp_ratio}};
  for (const auto& [name, value] : kRatios) {
    if (!(value > 0.0 && value <= 64.0)) {
      return std::string(name) + " must be in (0, 64], got " + std::to_string(value);
    }
  }
  if (architecture != "vggt" && architecture != "carve") {
    return "architecture '" + architecture + "' is unknown (vggt|carve)";
  }
  if (carve.enabled != (architecture == "carve")) {
    return "carve.enabled must be true exactly when architecture is \"carve\"";
  }
  if (patch_size <= 0 || img_size <= 0 || img_size % patch_size != 0) {
    return "img_size must be a positive multiple of patch_size";
  }
  const auto& e = encoder;
  if (e.embed_dim <= 0 || e.depth <= 0 || e.num_heads <= 0 || e.embed_dim % e.num_heads != 0) {
    return "encoder.embed_dim must be a positive multiple of encoder.num_heads";
  }
  if (e.mlp_ratio <= 0) return "encoder.mlp_ratio must be positive";
  if (e.num_register_tokens < 0) return "encoder.num_register_tokens must be >= 0";
  const auto& a = aggregator;
  if (a.embed_dim != e.embed_dim) {
    return "aggregator.embed_dim (" + std::to_string(a.embed_dim) +
           ") must equal encoder.embed_dim (" + std::to_string(e.embed_dim) + ")";
  }
  if (a.num_register_tokens != e.num_register_tokens) {
    return "aggregator.num_register_tokens must equal encoder.num_register_tokens";
  }
  if (a.depth <= 0 || a.num_heads <= 0 || a.embed_dim % a.num_heads != 0) {
    return "aggregator.embed_dim must be a positive multiple of aggregator.num_heads";
  }
  if (a.rope_freq > 0 && (a.embed_dim / a.num_heads) % 4 != 0) {
    return "aggregator head dim must be a multiple of 4 for the 2D RoPE";
  }
  if (a.mlp_ratio <= 0) return "aggregator.mlp_ratio must be positive";
  std::vector<std::string> order = a.aa_order;
  std::sort(order.begin(), order.end());
  if (order != std::vector<std::string>{"frame", "global"}) {
    return "aggregator.aa_order must hold \"frame\" and \"global\" once each";
  }
  if (a.aa_block_size <= 0 || a.depth % a.aa_block_size != 0) {
    return "aggregator.depth must be a multiple of aggregator.aa_block_size";
  }
  const auto& c = camera_head;
  if (c.dim_in != 2 * a.embed_dim) {
    return "camera_head.dim_in (" + std::to_string(c.dim_in) +
           ") must be 2 * aggregator.embed_dim (" + std::to_string(2 * a.embed_dim) + ")";
  }
  if (c.trunk_depth <= 0 || c.num_heads <= 0 || c.dim_in % c.num_heads != 0) {
    return "camera_head.dim_in must be a positive multiple of camera_head.num_heads";
  }
  if (c.iterations <= 0) return "camera_head.iterations must be positive";
  if (c.pose_encoding != "absT_quaR_FoV") {
    return "camera_head.pose_encoding '" + c.pose_encoding + "' is unknown (absT_quaR_FoV)";
  }
  if (auto err = checkDpt("depth_head", depth_head, a.depth); !err.empty()) return err;
  if (auto err = checkDpt("point_head", point_head, a.depth); !err.empty()) return err;
  if (carve.enabled) {
    if (carve.highres_scale < 1) return "carve.highres_scale must be >= 1";
    if (carve.fusion_blocks < 0) return "carve.fusion_blocks must be >= 0";
    if (carve.num_heads <= 0 || a.embed_dim % carve.num_heads != 0) {
      return "aggregator.embed_dim must be a multiple of carve.num_heads";
    }
  }
  return "";
}

ModelConfig ModelConfig::fromJson(const std::string& text, const std::string& source) {
  json root;
  try {
    root = json::parse(text);
  } catch (const json::exception& e) {  // parse_error; out_of_range for numbers beyond double
    throw Error("model config " + source + ": invalid JSON: " + e.what());
  }
  ModelConfig m;
  SectionReader r(root, "", source);
  r.read("architecture", m.architecture);
  r.read("img_size", m.img_size);
  r.read("patch_size", m.patch_size);
  r.section("encoder", [&](SectionReader& s) {
    auto& c = m.encoder;
    s.read("embed_dim", c.embed_dim);
    s.read("depth", c.depth);
    s.read("num_heads", c.num_heads);
    s.read("mlp_ratio", c.mlp_ratio);
    s.read("num_register_tokens", c.num_register_tokens);
    s.read("layerscale", c.layerscale);
    s.read("interpolate_antialias", c.interpolate_antialias);
    s.read("interpolate_offset", c.interpolate_offset);
  });
  r.section("aggregator", [&](SectionReader& s) {
    auto& c = m.aggregator;
    s.read("embed_dim", c.embed_dim);
    s.read("depth", c.depth);
    s.read("num_heads", c.num_heads);
    s.read("mlp_ratio", c.mlp_ratio);
    s.read("num_register_tokens", c.num_register_tokens);
    s.read("qk_norm", c.qk_norm);
    s.read("rope_freq", c.rope_freq);
    s.read("aa_order", c.aa_order);
    s.read("aa_block_size", c.aa_block_size);
  });
  r.section("camera_head", [&](SectionReader& s) {
    auto& c = m.camera_head;
    s.read("dim_in", c.dim_in);
    s.read("trunk_depth", c.trunk_depth);
    s.read("num_heads", c.num_heads);
    s.read("mlp_ratio", c.mlp_ratio);
    s.read("iterations", c.iterations);
    s.read("pose_encoding", c.pose_encoding);
  });
  r.section("depth_head", [&](SectionReader& s) { readDpt(s, m.depth_head); });
  r.section("point_head", [&](SectionReader& s) { readDpt(s, m.point_head); });
  // A "carve" architecture enables the branch unless the file says otherwise.
  m.carve.enabled = m.architecture == "carve";
  r.section("carve", [&](SectionReader& s) {
    auto& c = m.carve;
    s.read("enabled", c.enabled);
    s.read("highres_scale", c.highres_scale);
    s.read("fusion_blocks", c.fusion_blocks);
    s.read("num_heads", c.num_heads);
    s.read("gate_init", c.gate_init);
  });
  r.finish();
  if (const std::string err = m.validate(); !err.empty()) {
    throw Error("model config " + source + ": " + err);
  }
  return m;
}

ModelConfig ModelConfig::fromFile(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw Error("model config " + path + ": cannot open the file");
  std::stringstream buffer;
  buffer << in.rdbuf();
  return fromJson(buffer.str(), path);
}

ModelConfig ModelConfig::named(const std::string& name) {
  ModelConfig m;
  if (name == "vggt-1b") return m;
  if (name == "carve-1b") {
    m.architecture = "carve";
    m.carve.enabled = true;
    return m;
  }
  throw Error("unknown architecture name '" + name + "' (vggt-1b|carve-1b)");
}

}  // namespace carve::engine
