#include "carve_ros/core/common/thread_priority.h"

#include <atomic>
#include <future>
#include <thread>

#include <gtest/gtest.h>

#include "carve_ros/core/common/worker_queue.h"

namespace carve {
namespace {

TEST(ThreadPriority, SetsTheCallingThreadOnlyAndThreadsItStartsInherit) {
  const int before = threadNice();
  int in_thread = -1, in_child = -1;
  std::string why;
  std::thread([&] {
    why = setThreadNice(before + 5);
    in_thread = threadNice();
    std::thread([&] { in_child = threadNice(); }).join();
  }).join();
  EXPECT_EQ(why, "");
  EXPECT_EQ(in_thread, before + 5);
  EXPECT_EQ(in_child, before + 5);
  EXPECT_EQ(threadNice(), before);  // per thread, not per process
}

TEST(ThreadPriority, RejectsValuesOutsideTheRangeNamingIt) {
  EXPECT_NE(setThreadNice(-1).find("[0, 19], got -1"), std::string::npos);
  EXPECT_NE(setThreadNice(20).find("got 20"), std::string::npos);
}

TEST(ThreadPriority, WorkerQueueRunsItsHandlerAtTheNiceItWasGiven) {
  std::promise<int> seen;
  WorkerQueue<int>::Options options;
  options.name = "niced worker";
  options.nice = threadNice() + 7;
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
