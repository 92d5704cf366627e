#include "carve_ros/core/common/log.h"

#include <gtest/gtest.h>

#include <utility>
#include <vector>

namespace carve {
namespace {

TEST(LogTest, SinkReceivesFormattedLinesAtTheirLevel) {
  std::vector<std::pair<LogLevel, std::string>> received;
  setLogSink(
      [&](LogLevel level, const std::string& message) { received.emplace_back(level, message); });
  CARVE_LOG(kWarn) << "window " << 3 << " rejected";
  CARVE_LOG(kInfo) << "ok";
  setLogSink(nullptr);
  ASSERT_EQ(received.size(), 2u);
  EXPECT_EQ(received[0].first, LogLevel::kWarn);
  EXPECT_EQ(received[0].second, "window 3 rejected");
  EXPECT_EQ(received[1].first, LogLevel::kInfo);
}

}  // namespace
}  // namespace carve
