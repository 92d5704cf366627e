#pragma once

#include <gtest/gtest.h>

#include <cstdlib>
#include <filesystem>
#include <string>

namespace carve::test {

// ../shared beside the checkout (CI has it), or $CARVE_SHARED_DIR. Empty when absent.
inline std::filesystem::path sharedDir() {
  if (const char* env = std::getenv("CARVE_SHARED_DIR")) return env;
  std::filesystem::path candidate = std::filesystem::path(CARVE_SOURCE_DIR) / ".." / "shared";
  if (std::filesystem::is_directory(candidate)) return std::filesystem::canonical(candidate);
  return {};
}

// The path of a file or folder under shared/, or empty when it is not there.
inline std::filesystem::path sharedPath(const std::string& relative) {
  const auto root = sharedDir();
  if (root.empty()) return {};
  const auto path = root / relative;
  return std::filesystem::exists(path) ? path : std::filesystem::path{};
}

}  // namespace carve::test

namespace carve::test {
// CI always has ../shared: there a missing shared input is a failure, not a skip.
inline bool inCi() {
  const char* ci = std::getenv("CI");
  return ci != nullptr && std::string(ci) == "true";
}
}  // namespace carve::test

// Skips the current test, saying which shared file is missing and why the test needs it; with
// CI=true it fails instead (a skipped parity test is no proof).
#define CARVE_REQUIRE_SHARED(var, relative)                                                 \
  const std::filesystem::path var = ::carve::test::sharedPath(relative);                    \
  if (var.empty()) {                                                                        \
    if (::carve::test::inCi()) {                                                            \
      FAIL() << "../shared/" << (relative) << " is absent, and CI=true always has ../shared"; \
    }                                                                                       \
    GTEST_SKIP() << "SKIPPED: ../shared/" << (relative)                                     \
                 << " is absent (set CARVE_SHARED_DIR to the shared folder to run this)";   \
  }
