#pragma once

#include <functional>
#include <sstream>
#include <string>
#include <utility>
#include <vector>

#include <ros/node_handle.h>

namespace carve_ros {

// One private parameter: its name, what it means, how to show its default and how to read it.
// A table of these drives loading, the unknown-key check and the README's parameter tables, so
// the three cannot drift apart.
template <typename Config>
struct ParamEntry {
  std::string name;
  std::string doc;
  std::function<std::string(const Config&)> show;
  // Reads the parameter (default: the config's current value); returns an error naming the
  // parameter when the value is invalid (an unknown enum name), else "".
  std::function<std::string(const ros::NodeHandle&, Config&)> load;
};

template <typename T>
std::string showValue(const T& value) {
  std::ostringstream out;
  out << std::boolalpha << value;
  return out.str();
}
inline std::string showValue(const std::string& value) { return "\"" + value + "\""; }

// param<int>("window_size", [](Config& c) -> int& { return c.pipeline.window_size; }, "...")
template <typename T, typename Config, typename Access>
ParamEntry<Config> param(const std::string& name, Access access, const std::string& doc) {
  ParamEntry<Config> entry;
  entry.name = name;
  entry.doc = doc;
  entry.show = [access](const Config& config) {
    return showValue(access(const_cast<Config&>(config)));
  };
  entry.load = [name, access](const ros::NodeHandle& nh, Config& config) {
    T& field = access(config);
    nh.param<T>(name, field, field);
    return std::string();
  };
  return entry;
}

// An enum read by name, with the valid names listed when the value is not one of them.
template <typename Enum, typename Config, typename Access>
ParamEntry<Config> enumParam(const std::string& name, Access access,
                             const std::vector<std::pair<std::string, Enum>>& names,
                             const std::string& doc) {
  std::string valid;
  for (const auto& n : names) valid += (valid.empty() ? "" : ", ") + n.first;
  auto nameOf = [names](Enum value) {
    for (const auto& n : names)
      if (n.second == value) return n.first;
    return std::string("?");
  };
  ParamEntry<Config> entry;
  entry.name = name;
  entry.doc = doc + " (" + valid + ")";
  entry.show = [access, nameOf](const Config& config) {
    return showValue(nameOf(access(const_cast<Config&>(config))));
  };
  entry.load = [name, access, names, valid, nameOf](const ros::NodeHandle& nh, Config& config) {
    Enum& field = access(config);
    std::string text;
    nh.param<std::string>(name, text, nameOf(field));
    for (const auto& n : names) {
      if (n.first == text) {
        field = n.second;
        return std::string();
      }
    }
    return "~" + name + " is '" + text + "'; valid: " + valid;
  };
  return entry;
}

// Private parameter names set on the server that no entry of the table reads (typos, stale
// keys): the nodelet warns about each one by name.
template <typename Config>
std::vector<std::string> unknownParams(const ros::NodeHandle& pnh,
                                       const std::vector<ParamEntry<Config>>& table) {
  std::vector<std::string> names;
  std::vector<std::string> unknown;
  if (!pnh.getParamNames(names)) return unknown;
  const std::string prefix = pnh.getNamespace() + "/";
  for (const auto& full : names) {
    if (full.compare(0, prefix.size(), prefix) != 0) continue;
    const std::string key = full.substr(prefix.size());
    bool known = false;
    for (const auto& entry : table) {
      // A dict-valued entry ("tiny/x") counts as known through its first component.
      if (key == entry.name || key.compare(0, entry.name.size() + 1, entry.name + "/") == 0) {
        known = true;
        break;
      }
    }
    if (!known) unknown.push_back(key);
  }
  return unknown;
}

// The table as a Markdown table (| parameter | default | meaning |) for the README.
template <typename Config>
std::string markdownTable(const std::vector<ParamEntry<Config>>& table) {
  const Config defaults{};
  std::ostringstream out;
  out << "| parameter | default | meaning |\n|---|---|---|\n";
  for (const auto& entry : table) {
    out << "| `~" << entry.name << "` | `" << entry.show(defaults) << "` | " << entry.doc << " |\n";
  }
  return out.str();
}

}  // namespace carve_ros
