#pragma once

// Shared pieces of the libFuzzer harnesses (test/fuzz/*_fuzz.cpp): a scratch file for readers
// that take a path, a silent core log, and the rule for what counts as a finding.

#include <unistd.h>

#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <exception>
#include <string>
#include <typeinfo>

#include "carve_ros/core/common/error.h"
#include "carve_ros/core/common/log.h"

namespace carve::fuzz {

// Core readers log (BagDataset says what it found); a fuzzer runs them millions of times.
inline void silenceCoreLog() {
  carve::setLogSink([](carve::LogLevel, const std::string&) {});
}

// A per-process scratch file (in /dev/shm when there is one) that each input is written to, for
// readers that only take a path. Removed when the process exits normally.
class ScratchFile {
 public:
  explicit ScratchFile(const std::string& name) {
    const char* dir = access("/dev/shm", W_OK) == 0 ? "/dev/shm" : "/tmp";
    path_ = std::string(dir) + "/carve_fuzz_" + name + "_" + std::to_string(getpid());
  }
  ~ScratchFile() { std::remove(path_.c_str()); }
  const std::string& write(const std::uint8_t* data, std::size_t size) const {
    std::FILE* f = std::fopen(path_.c_str(), "wb");
    if (f == nullptr || (size > 0 && std::fwrite(data, 1, size, f) != size)) {
      std::perror(path_.c_str());
      std::abort();  // the harness itself is broken, not the code under test
    }
    std::fclose(f);
    return path_;
  }

 private:
  std::string path_;
};

// The process's scratch file for `target`: made on first use, removed at normal exit.
inline const ScratchFile& scratchFile(const std::string& target) {
  static const ScratchFile file(target);
  return file;
}

// A property the code under test promises was broken: a finding, reported like a crash.
[[noreturn]] inline void violated(const char* target, const std::string& what) {
  std::fprintf(stderr, "==carve-fuzz== %s: property violated: %s\n", target, what.c_str());
  std::abort();
}

// CARVE_FUZZ_VERBOSE=1 prints each rejection (to check what a corpus exercises).
inline bool verbose() {
  static const bool on = std::getenv("CARVE_FUZZ_VERBOSE") != nullptr;
  return on;
}

// Runs `body`; carve::Error is the documented way to reject input. Anything else escaping is a
// finding (in a nodelet it would end the manager): print it and abort so libFuzzer saves the
// input. Sanitizer reports abort on their own.
template <typename Body>
void expectOnlyCarveErrors(const char* target, Body&& body) {
  try {
    body();
    if (verbose()) std::fprintf(stderr, "[%s] accepted\n", target);
  } catch (const carve::Error& e) {
    if (verbose()) std::fprintf(stderr, "[%s] rejected: %s\n", target, e.what());
  } catch (const std::exception& e) {
    std::fprintf(stderr, "==carve-fuzz== %s: exception other than carve::Error escaped: %s: %s\n",
                 target, typeid(e).name(), e.what());
    std::abort();
  } catch (...) {
    std::fprintf(stderr, "==carve-fuzz== %s: non-std exception escaped\n", target);
    std::abort();
  }
}

}  // namespace carve::fuzz
