#include "internal/dataset_options.h"

#include <cstdlib>

#include "carve_ros/core/common/error.h"

namespace carve::dataset::internal {
namespace {

std::string join(const std::vector<std::string>& items) {
  std::string out;
  for (const auto& item : items) out += (out.empty() ? "" : ", ") + item;
  return out;
}

}  // namespace

DatasetOptions DatasetOptions::parse(const std::string& spec) {
  DatasetOptions options;
  options.spec_ = spec;
  const auto colon = spec.find(':');
  options.kind_ = spec.substr(0, colon);
  if (colon == std::string::npos) return options;
  // The first comma-separated item is the path unless it is itself "key=value" (as in
  // "sim:frames=60"); later items are always options.
  std::string rest = spec.substr(colon + 1);
  std::size_t start = 0;
  bool first = true;
  while (start <= rest.size()) {
    const auto comma = rest.find(',', start);
    const std::string item =
        rest.substr(start, comma == std::string::npos ? std::string::npos : comma - start);
    start = comma == std::string::npos ? rest.size() + 1 : comma + 1;
    const auto eq = item.find('=');
    if (first && eq == std::string::npos) {
      options.path_ = item;
    } else if (!item.empty()) {
      if (eq == std::string::npos || eq == 0) {
        throw Error("dataset spec '" + spec + "': expected key=value options, got '" + item + "'");
      }
      const std::string key = item.substr(0, eq);
      if (options.values_.count(key)) {
        throw Error("dataset spec '" + spec + "': option '" + key + "' given twice");
      }
      options.order_.push_back(key);
      options.values_[key] = item.substr(eq + 1);
    }
    first = false;
  }
  return options;
}

std::optional<std::string> DatasetOptions::take(const std::string& key) {
  const auto it = values_.find(key);
  if (it == values_.end()) return std::nullopt;
  std::string value = it->second;
  values_.erase(it);
  return value;
}

std::optional<double> DatasetOptions::takeDouble(const std::string& key) {
  const auto text = take(key);
  if (!text) return std::nullopt;
  char* end = nullptr;
  const double value = std::strtod(text->c_str(), &end);
  if (text->empty() || *end != '\0') {
    throw Error("dataset spec '" + spec_ + "': option " + key + " expects a number, got '" + *text +
                "'");
  }
  return value;
}

std::optional<long> DatasetOptions::takeInt(const std::string& key) {
  const auto text = take(key);
  if (!text) return std::nullopt;
  char* end = nullptr;
  const long value = std::strtol(text->c_str(), &end, 10);
  if (text->empty() || *end != '\0') {
    throw Error("dataset spec '" + spec_ + "': option " + key + " expects an integer, got '" +
                *text + "'");
  }
  return value;
}

std::vector<std::string> DatasetOptions::remaining() const {
  std::vector<std::string> out;
  for (const auto& key : order_) {
    const auto it = values_.find(key);
    if (it != values_.end()) out.push_back(key + "=" + it->second);
  }
  return out;
}

void DatasetOptions::requireAllTaken(const std::vector<std::string>& valid) const {
  for (const auto& key : order_) {
    if (values_.count(key)) {
      throw Error("dataset spec '" + spec_ + "': unknown option '" + key + "' for kind '" + kind_ +
                  "' (valid: " + join(valid) + ")");
    }
  }
}

}  // namespace carve::dataset::internal
