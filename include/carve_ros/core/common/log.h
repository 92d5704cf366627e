#pragma once

#include <functional>
#include <sstream>
#include <string>

namespace carve {

enum class LogLevel { kDebug, kInfo, kWarn, kError };

// Core code logs through a sink so the ROS layer can route messages to rosout and the CLI
// tools to stderr. The default sink writes "[carve LEVEL] message" to stderr.
using LogSink = std::function<void(LogLevel, const std::string&)>;

void setLogSink(LogSink sink);
void log(LogLevel level, const std::string& message);

// Streams into a message and logs it on destruction: CARVE_LOG(kWarn) << "x=" << x;
class LogLine {
 public:
  explicit LogLine(LogLevel level) : level_(level) {}
  ~LogLine() { log(level_, stream_.str()); }
  template <typename T>
  LogLine& operator<<(const T& value) {
    stream_ << value;
    return *this;
  }

 private:
  LogLevel level_;
  std::ostringstream stream_;
};

}  // namespace carve

#define CARVE_LOG(level) ::carve::LogLine(::carve::LogLevel::level)
