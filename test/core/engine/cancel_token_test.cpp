#include "carve_ros/core/engine/cancel_token.h"

#include <gtest/gtest.h>

#include <string>
#include <thread>

namespace carve::engine {
namespace {

std::string cancelMessage(const CancelToken& token, const char* stage, int index) {
  try {
    token.check(stage, index);
  } catch (const Cancelled& e) {
    return e.what();
  }
  return {};
}

TEST(CancelToken, ThrowsCancelledNamingTheCheckPointUntilCleared) {
  CancelToken token;
  EXPECT_NO_THROW(token.check("aggregator frame block", 3));
  token.cancel();
  EXPECT_TRUE(token.cancelled());
  EXPECT_EQ(cancelMessage(token, "aggregator frame block", 3),
            "forward cancelled before aggregator frame block 3");
  EXPECT_EQ(cancelMessage(token, "forward", -1), "forward cancelled before forward");
  // Cancelled is a carve::Error: a boundary that reports errors still catches it.
  EXPECT_THROW(token.check("forward"), Error);
  token.clear();
  EXPECT_FALSE(token.cancelled());
  EXPECT_NO_THROW(token.check("forward"));
  EXPECT_NO_THROW(checkCancel(nullptr, "forward"));  // no token: never cancelled
}

TEST(CancelToken, TheHookRunsBeforeTheFlagIsRead) {
  CancelToken token;
  std::string seen;
  token.setHook([&](const char* stage, int index) {
    seen = std::string(stage) + "/" + std::to_string(index);
    if (index == 2) token.cancel();
  });
  EXPECT_NO_THROW(checkCancel(&token, "encoder block", 1));
  EXPECT_EQ(seen, "encoder block/1");
  EXPECT_THROW(checkCancel(&token, "encoder block", 2), Cancelled);
  EXPECT_EQ(seen, "encoder block/2");
}

TEST(CancelToken, ACancelFromAnotherThreadIsSeen) {
  CancelToken token;
  std::thread other([&token] { token.cancel(); });
  other.join();  // join orders the store before this thread's load
  EXPECT_THROW(token.check("forward"), Cancelled);
}

}  // namespace
}  // namespace carve::engine
