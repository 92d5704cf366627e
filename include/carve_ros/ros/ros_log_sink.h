#pragma once

#include <string>

// Routes the core's log (carve::log, CARVE_LOG) to rosout while any nodelet of this package is
// loaded, named after the nodelet whose thread logged and throttled per message kind: a core
// warning repeated every window ("window 12 rejected: ...") reaches rosout at most once every
// few seconds, with the number of repeats it stood for.
namespace carve_ros {

// Holds the sink installed for as long as one handle lives (one per nodelet); the last handle
// to go restores the core's default stderr sink.
class RosLogSinkHandle {
 public:
  RosLogSinkHandle();
  ~RosLogSinkHandle();
  RosLogSinkHandle(const RosLogSinkHandle&) = delete;
  RosLogSinkHandle& operator=(const RosLogSinkHandle&) = delete;
};

// Names the nodelet on whose behalf the current thread runs (set in callbacks and workers);
// restores the previous name when it goes out of scope.
class ScopedLogName {
 public:
  explicit ScopedLogName(const std::string& name);
  ~ScopedLogName();

 private:
  std::string previous_;
};

// The key under which repeats of a message are throttled: its text with digits removed, so
// "window 12 rejected" and "window 13 rejected" count as one kind. Exposed for tests.
std::string throttleKey(const std::string& message);

}  // namespace carve_ros
