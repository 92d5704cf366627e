#include "carve_ros/core/engine/weights.h"

#include <cstring>
#include <fstream>
#include <map>
#include <sstream>
#include <unordered_map>

#include <ATen/ATen.h>
#include <nlohmann/json.hpp>

#include "carve_ros/core/common/error.h"

namespace carve::engine {
namespace {

constexpr std::size_t kMaxListed = 20;

std::string shapeString(at::IntArrayRef shape) {
  std::ostringstream out;
  out << '[';
  for (std::size_t i = 0; i < shape.size(); ++i) out << (i ? "," : "") << shape[i];
  out << ']';
  return out.str();
}

bool startsWith(const std::string& s, const std::string& prefix) {
  return s.compare(0, prefix.size(), prefix) == 0;
}

void appendList(std::ostringstream& out, const std::string& title,
                const std::vector<std::string>& items) {
  if (items.empty()) return;
  out << "\n  " << items.size() << ' ' << title << ':';
  for (std::size_t i = 0; i < items.size() && i < kMaxListed; ++i) out << "\n    " << items[i];
  if (items.size() > kMaxListed) out << "\n    ... and " << items.size() - kMaxListed << " more";
}

at::ScalarType scalarType(DType dtype) {
  switch (dtype) {
    case DType::kF32:
      return at::kFloat;
    case DType::kF16:
      return at::kHalf;
    case DType::kBF16:
      return at::kBFloat16;
  }
  return at::kFloat;
}

}  // namespace

KeyMapping KeyMapping::fromJsonFile(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw Error("key mapping '" + path + "': cannot open");
  nlohmann::json json;
  try {
    in >> json;
  } catch (const nlohmann::json::exception& e) {
    throw Error("key mapping '" + path + "': not valid JSON: " + e.what());
  }
  if (!json.is_object()) throw Error("key mapping '" + path + "': expected a JSON object");
  KeyMapping mapping;
  for (auto it = json.begin(); it != json.end(); ++it) {
    if (it.key() == "rename") {
      if (!it.value().is_object()) {
        throw Error("key mapping '" + path + "': \"rename\" must be an object of strings");
      }
      for (auto r = it.value().begin(); r != it.value().end(); ++r) {
        if (!r.value().is_string()) {
          throw Error("key mapping '" + path + "': rename of '" + r.key() +
                      "' must be a string, found " + r.value().dump());
        }
        mapping.rename.emplace_back(r.key(), r.value().get<std::string>());
      }
    } else if (it.key() == "ignore") {
      if (!it.value().is_array()) {
        throw Error("key mapping '" + path + "': \"ignore\" must be an array of strings");
      }
      for (const auto& prefix : it.value()) {
        if (!prefix.is_string()) {
          throw Error("key mapping '" + path + "': ignore entries must be strings, found " +
                      prefix.dump());
        }
        const std::string value = prefix.get<std::string>();
        if (mapping.ignoredBy(value) != value) mapping.ignore.push_back(value);
      }
    } else {
      throw Error("key mapping '" + path + "': unknown key \"" + it.key() +
                  "\" (expected \"rename\" or \"ignore\")");
    }
  }
  return mapping;
}

std::string KeyMapping::apply(const std::string& checkpoint_name) const {
  const std::pair<std::string, std::string>* best = nullptr;
  for (const auto& rule : rename) {
    if (startsWith(checkpoint_name, rule.first) &&
        (best == nullptr || rule.first.size() > best->first.size())) {
      best = &rule;
    }
  }
  if (best == nullptr) return checkpoint_name;
  return best->second + checkpoint_name.substr(best->first.size());
}

std::string KeyMapping::ignoredBy(const std::string& checkpoint_name) const {
  for (const auto& prefix : ignore) {
    if (startsWith(checkpoint_name, prefix)) return prefix;
  }
  return {};
}

std::string LoadReport::summary() const {
  std::ostringstream out;
  out << "loaded " << loaded << " tensors";
  if (renamed > 0) out << " (" << renamed << " renamed)";
  for (const auto& [prefix, count] : ignored) {
    out << "; ignored " << count << ' ' << prefix << "* tensors";
  }
  if (!missing_buffers.empty()) {
    out << "; " << missing_buffers.size() << " buffers not in the file kept their initial value";
  }
  return out.str();
}

at::Tensor toTensor(const TensorView& view) {
  const at::ScalarType type = scalarType(view.dtype);
  const auto item = static_cast<std::uintptr_t>(c10::elementSize(type));
  if (reinterpret_cast<std::uintptr_t>(view.data) % item != 0) {
    // Kernels assume element-aligned data: copy the bytes into a fresh tensor.
    at::Tensor aligned = at::empty(view.shape, at::TensorOptions().dtype(type));
    if (view.nbytes > 0) std::memcpy(aligned.data_ptr(), view.data, view.nbytes);
    return aligned;
  }
  void* data = const_cast<void*>(view.data);  // read-only mapping: callers never write
  return at::from_blob(data, view.shape, at::TensorOptions().dtype(type));
}

LoadReport loadWeights(torch::nn::Module& model, const SafetensorsFile& file,
                       const KeyMapping& mapping) {
  struct Target {
    at::Tensor tensor;
    bool is_buffer;
  };
  std::unordered_map<std::string, Target> targets;
  std::vector<std::string> model_order;
  for (const auto& item : model.named_parameters(/*recurse=*/true)) {
    targets.emplace(item.key(), Target{item.value(), false});
    model_order.push_back(item.key());
  }
  for (const auto& item : model.named_buffers(/*recurse=*/true)) {
    if (targets.emplace(item.key(), Target{item.value(), true}).second) {
      model_order.push_back(item.key());
    }
  }

  LoadReport report;
  std::map<std::string, std::size_t> ignored_counts;
  std::vector<std::string> unexpected, mismatched;
  std::vector<std::pair<const TensorView*, Target*>> copies;
  std::unordered_map<std::string, std::string> seen;  // model name -> checkpoint name
  for (const std::string& name : file.names()) {
    const std::string prefix = mapping.ignoredBy(name);
    if (!prefix.empty()) {
      ++ignored_counts[prefix];
      continue;
    }
    const std::string model_name = mapping.apply(name);
    const std::string shown = model_name == name ? name : name + " (as " + model_name + ")";
    const auto it = targets.find(model_name);
    if (it == targets.end()) {
      unexpected.push_back(shown);
      continue;
    }
    if (!seen.emplace(model_name, name).second) {
      unexpected.push_back(shown + ", which '" + seen[model_name] + "' already fills");
      continue;
    }
    const TensorView& view = file.tensor(name);
    if (at::IntArrayRef(view.shape) != it->second.tensor.sizes()) {
      mismatched.push_back(shown + ": checkpoint " + shapeString(view.shape) + " vs model " +
                           shapeString(it->second.tensor.sizes()));
      continue;
    }
    if (model_name != name) ++report.renamed;
    copies.emplace_back(&view, &it->second);
  }
  std::vector<std::string> missing;
  for (const std::string& name : model_order) {
    if (seen.count(name) != 0) continue;
    if (targets.at(name).is_buffer) {
      report.missing_buffers.push_back(name);
    } else {
      missing.push_back(name);
    }
  }
  if (!missing.empty() || !unexpected.empty() || !mismatched.empty()) {
    std::ostringstream out;
    out << "weights '" << file.path() << "' do not fit the model (" << targets.size()
        << " parameters and buffers, " << file.names().size() << " tensors in the file):";
    appendList(out, "missing from the checkpoint", missing);
    appendList(out, "unexpected in the checkpoint", unexpected);
    appendList(out, "with a different shape", mismatched);
    out << "\n  (a key-mapping JSON file can rename or ignore checkpoint prefixes)";
    throw Error(out.str());
  }

  at::NoGradGuard no_grad;
  // Tensor by tensor, in file order (sequential reads): convert into the parameter, then drop the
  // file's pages of that tensor, so that the process holds the model plus about one tensor of
  // the file instead of the model plus the whole file.
  for (const auto& [view, target] : copies) {
    target->tensor.copy_(toTensor(*view));
    file.release(*view);
  }
  report.loaded = copies.size();
  for (const auto& prefix : mapping.ignore) {
    const auto it = ignored_counts.find(prefix);
    if (it != ignored_counts.end()) report.ignored.emplace_back(prefix, it->second);
  }
  return report;
}

}  // namespace carve::engine
