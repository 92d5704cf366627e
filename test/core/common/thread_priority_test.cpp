#include "carve_ros/core/common/thread_priority.h"

#include <algorithm>
#include <future>
#include <optional>
#include <thread>

#include <gtest/gtest.h>

#include "carve_ros/core/common/worker_queue.h"

namespace carve {
namespace {

// A nice value above the test's own (which may itself run niced), or none when it is at 19.
std::optional<int> lowerThanNow() {
  const int now = threadNice();
  if (now >= 19) return std::nullopt;
  return std::min(now + 5, 19);
}

TEST(ThreadPriority, SetsTheCallingThreadOnlyAndThreadsItStartsInherit) {
  const int before = threadNice();
  const auto target = lowerThanNow();
  if (!target) GTEST_SKIP() << "the test runs at nice 19: no lower priority to set";
  int in_thread = -1, in_child = -1;
  std::string why;
  std::thread([&] {
    why = setThreadNice(*target);
    in_thread = threadNice();
    std::thread([&] { in_child = threadNice(); }).join();
  }).join();
  EXPECT_EQ(why, "");
  EXPECT_EQ(in_thread, *target);
  EXPECT_EQ(in_child, *target);
  EXPECT_EQ(threadNice(), before);  // per thread, not per process
}

TEST(ThreadPriority, RejectsValuesOutsideTheRangeNamingIt) {
  EXPECT_NE(setThreadNice(-1).find("[0, 19], got -1"), std::string::npos);
  EXPECT_NE(setThreadNice(20).find("got 20"), std::string::npos);
}

TEST(ThreadPriority, WorkerQueueRunsItsHandlerAtTheNiceItWasGiven) {
  const auto target = lowerThanNow();
  if (!target) GTEST_SKIP() << "the test runs at nice 19: no lower priority to set";
  std::promise<int> seen;
  WorkerQueue<int>::Options options;
  options.name = "niced worker";
  options.nice = *target;
  WorkerQueue<int> queue(
      options, [&](int&) { seen.set_value(threadNice()); },
      [](const std::string& what) { ADD_FAILURE() << what; });
  queue.push(1);
  auto future = seen.get_future();
  ASSERT_EQ(future.wait_for(std::chrono::seconds(10)), std::future_status::ready);
  EXPECT_EQ(future.get(), options.nice);
}

}  // namespace
}  // namespace carve
