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

// A long operation abandoned because another thread asked for it (WindowEngine::cancel() during
// a forward, so that a nodelet unloads within a block's time instead of a window's). Derives
// from Error so that a boundary that reports errors still catches it; catch it before Error
// where an abandoned window must not be counted as a bad one.
class Cancelled : public Error {
 public:
  explicit Cancelled(const std::string& message) : Error(message) {}
};

}  // namespace carve
