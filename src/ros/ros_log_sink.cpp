#include "carve_ros/ros/ros_log_sink.h"

#include <chrono>
#include <map>
#include <mutex>

#include <ros/console.h>

#include "carve_ros/core/common/log.h"

namespace carve_ros {
namespace {

constexpr double kThrottleS = 5.0;
thread_local std::string t_log_name;

struct SinkState {
  std::mutex mutex;          // `seen`; taken inside carve::log's own lock
  std::mutex handles_mutex;  // `handles`; never held while logging (lock order)
  int handles = 0;
  struct Seen {
    std::chrono::steady_clock::time_point last;
    int suppressed = 0;
  };
  std::map<std::string, Seen> seen;
};

SinkState& state() {
  static SinkState s;
  return s;
}

void emit(carve::LogLevel level, const std::string& message) {
  const std::string name = t_log_name.empty() ? "carve core" : t_log_name;
  int repeats = 0;
  if (level != carve::LogLevel::kError) {
    SinkState& s = state();
    std::lock_guard<std::mutex> lock(s.mutex);
    if (s.seen.size() > 256) s.seen.clear();  // bounded: kinds of messages, not messages
    auto& seen = s.seen[std::to_string(static_cast<int>(level)) + throttleKey(message)];
    const auto now = std::chrono::steady_clock::now();
    if (seen.last.time_since_epoch().count() != 0 &&
        std::chrono::duration<double>(now - seen.last).count() < kThrottleS) {
      ++seen.suppressed;
      return;
    }
    repeats = seen.suppressed;
    seen.suppressed = 0;
    seen.last = now;
  }
  const std::string more =
      repeats > 0 ? " (and " + std::to_string(repeats) + " more like it in the last seconds)" : "";
  switch (level) {
    case carve::LogLevel::kDebug:
      ROS_DEBUG_NAMED("core", "[%s] %s", name.c_str(), message.c_str());
      break;
    case carve::LogLevel::kInfo:
      ROS_INFO_NAMED("core", "[%s] %s%s", name.c_str(), message.c_str(), more.c_str());
      break;
    case carve::LogLevel::kWarn:
      ROS_WARN_NAMED("core", "[%s] %s%s", name.c_str(), message.c_str(), more.c_str());
      break;
    case carve::LogLevel::kError:
      ROS_ERROR_NAMED("core", "[%s] %s", name.c_str(), message.c_str());
      break;
  }
}

}  // namespace

std::string throttleKey(const std::string& message) {
  std::string key;
  key.reserve(message.size());
  for (char c : message.substr(0, 120)) {
    if (c < '0' || c > '9') key.push_back(c);
  }
  return key;
}

RosLogSinkHandle::RosLogSinkHandle() {
  SinkState& s = state();
  std::lock_guard<std::mutex> lock(s.handles_mutex);
  if (s.handles++ == 0) carve::setLogSink(&emit);
}

RosLogSinkHandle::~RosLogSinkHandle() {
  SinkState& s = state();
  std::lock_guard<std::mutex> lock(s.handles_mutex);
  if (--s.handles == 0) carve::setLogSink(nullptr);
}

ScopedLogName::ScopedLogName(const std::string& name) : previous_(t_log_name) { t_log_name = name; }

ScopedLogName::~ScopedLogName() { t_log_name = previous_; }

}  // namespace carve_ros
