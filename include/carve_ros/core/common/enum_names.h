#pragma once

#include <string>
#include <utility>
#include <vector>

#include "carve_ros/core/common/error.h"

namespace carve {

// Name <-> value tables for the enums that appear in parameters and command lines.
template <typename E>
using EnumNames = std::vector<std::pair<std::string, E>>;

// The value called `name`; throws carve::Error "<what>: unknown name 'x', expected one of: ...".
template <typename E>
E enumFromName(const EnumNames<E>& names, const std::string& name, const std::string& what) {
  std::string valid;
  for (const auto& [n, e] : names) {
    if (n == name) return e;
    valid += (valid.empty() ? "" : ", ") + n;
  }
  throw Error(what + ": unknown name '" + name + "', expected one of: " + valid);
}

// The name of `value`, "unknown" when the table lacks it.
template <typename E>
std::string enumName(const EnumNames<E>& names, E value) {
  for (const auto& [n, e] : names) {
    if (e == value) return n;
  }
  return "unknown";
}

}  // namespace carve
