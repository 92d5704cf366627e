#pragma once

#include <functional>
#include <sstream>
#include <string>
#include <type_traits>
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

// Reads ~name into value when it is set (fromParamValue: the value as the server holds it). A
// value of another type is an error naming the key (roscpp's param() would silently keep the
// default, or round 4.5 to an int); an int is accepted where a double is expected. Returns ""
// or the error; `value` is unchanged on error.
// "4.5 (a double)" for error messages.
inline std::string describeParamValue(XmlRpc::XmlRpcValue& raw) {
  using V = XmlRpc::XmlRpcValue;
  std::ostringstream out;
  raw.write(out);
  switch (raw.getType()) {
    case V::TypeBoolean:
      out << " (a bool)";
      break;
    case V::TypeInt:
      out << " (an integer)";
      break;
    case V::TypeDouble:
      out << " (a double)";
      break;
    case V::TypeString:
      out << " (a string)";
      break;
    case V::TypeArray:
      out << " (a list)";
      break;
    case V::TypeStruct:
      out << " (a dictionary)";
      break;
    default:
      out << " (of another type)";
      break;
  }
  return out.str();
}

template <typename T>
std::string fromParamValue(const std::string& name, XmlRpc::XmlRpcValue& raw, T& value) {
  using V = XmlRpc::XmlRpcValue;
  const V::Type type = raw.getType();
  if constexpr (std::is_same_v<T, bool>) {
    if (type == V::TypeBoolean) {
      value = static_cast<bool>(raw);
      return "";
    }
    return "~" + name + " is " + describeParamValue(raw) + "; expected a bool (true/false)";
  } else if constexpr (std::is_same_v<T, int>) {
    if (type == V::TypeInt) {
      value = static_cast<int>(raw);
      return "";
    }
    return "~" + name + " is " + describeParamValue(raw) + "; expected an integer";
  } else if constexpr (std::is_floating_point_v<T>) {
    if (type == V::TypeDouble) {
      value = static_cast<T>(static_cast<double>(raw));
      return "";
    }
    if (type == V::TypeInt) {
      value = static_cast<T>(static_cast<int>(raw));
      return "";
    }
    return "~" + name + " is " + describeParamValue(raw) + "; expected a number";
  } else {
    static_assert(std::is_same_v<T, std::string>, "parameters are bool, int, float, string");
    if (type == V::TypeString) {
      value = static_cast<std::string>(raw);
      return "";
    }
    return "~" + name + " is " + describeParamValue(raw) + "; expected a string";
  }
}

template <typename T>
std::string readParam(const ros::NodeHandle& nh, const std::string& name, T& value) {
  XmlRpc::XmlRpcValue raw;
  if (!nh.getParam(name, raw)) return "";
  return fromParamValue(name, raw, value);
}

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
    return readParam<T>(nh, name, access(config));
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
    std::string text = nameOf(field);
    if (std::string error = readParam<std::string>(nh, name, text); !error.empty()) return error;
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
