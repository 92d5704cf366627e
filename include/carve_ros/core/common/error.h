#pragma once

#include <stdexcept>
#include <string>

namespace carve {

// The one exception type for bad user input (a file, a tensor, a shape, a config value).
// The message names the item and says what was expected and what was found.
class Error : public std::runtime_error {
 public:
  explicit Error(const std::string& message) : std::runtime_error(message) {}
};

}  // namespace carve
