#include "carve_ros/core/common/log.h"

#include <iostream>
#include <mutex>

namespace carve {
namespace {

std::mutex& sinkMutex() {
  static std::mutex mutex;
  return mutex;
}

LogSink& sink() {
  static LogSink current;
  return current;
}

const char* levelName(LogLevel level) {
  switch (level) {
    case LogLevel::kDebug:
      return "DEBUG";
    case LogLevel::kInfo:
      return "INFO";
    case LogLevel::kWarn:
      return "WARN";
    case LogLevel::kError:
      return "ERROR";
  }
  return "?";
}

}  // namespace

void setLogSink(LogSink new_sink) {
  std::lock_guard<std::mutex> lock(sinkMutex());
  sink() = std::move(new_sink);
}

void log(LogLevel level, const std::string& message) {
  std::lock_guard<std::mutex> lock(sinkMutex());
  if (sink()) {
    sink()(level, message);
    return;
  }
  if (level == LogLevel::kDebug) return;
  std::cerr << "[carve " << levelName(level) << "] " << message << std::endl;
}

}  // namespace carve
