#include "carve_ros/core/common/worker_queue.h"

#include <gtest/gtest.h>

#include <atomic>
#include <chrono>
#include <future>
#include <stdexcept>
#include <thread>
#include <vector>

namespace carve {
namespace {

using namespace std::chrono_literals;

// Blocks the worker inside the handler until released, so a test controls what is queued.
struct Gate {
  std::promise<void> entered;
  std::promise<void> release;
};

TEST(WorkerQueue, HandlesItemsInOrder) {
  std::mutex mutex;
  std::vector<int> seen;
  std::promise<void> done;
  WorkerQueue<int> queue(
      {"test", 100, 0},
      [&](int& i) {
        std::lock_guard<std::mutex> lock(mutex);
        seen.push_back(i);
        if (i == 9) done.set_value();
      },
      [](const std::string&) {});
  for (int i = 0; i < 10; ++i) EXPECT_TRUE(queue.push(i));
  ASSERT_EQ(done.get_future().wait_for(5s), std::future_status::ready);
  std::lock_guard<std::mutex> lock(mutex);
  EXPECT_EQ(seen, (std::vector<int>{0, 1, 2, 3, 4, 5, 6, 7, 8, 9}));
}

TEST(WorkerQueue, DropsTheOldestOrdinaryItemButNeverAKeptOne) {
  Gate gate;
  std::mutex mutex;
  std::vector<int> seen;
  std::promise<void> done;
  auto release = gate.release.get_future().share();
  WorkerQueue<int> queue(
      {"test", 2, 0},
      [&](int& i) {
        if (i == 0) {
          gate.entered.set_value();
          release.wait();
        }
        std::lock_guard<std::mutex> lock(mutex);
        seen.push_back(i);
        if (i == 5) done.set_value();
      },
      [](const std::string&) {});
  queue.push(0);
  ASSERT_EQ(gate.entered.get_future().wait_for(5s), std::future_status::ready);
  EXPECT_TRUE(queue.push(100, /*keep=*/true));  // a reset: must survive
  EXPECT_TRUE(queue.push(1));
  EXPECT_TRUE(queue.push(2));
  EXPECT_FALSE(queue.push(3));  // drops 1
  EXPECT_FALSE(queue.push(4));  // drops 2
  EXPECT_FALSE(queue.push(5));  // drops 3
  EXPECT_EQ(queue.dropped(), 3u);
  gate.release.set_value();
  ASSERT_EQ(done.get_future().wait_for(5s), std::future_status::ready);
  std::lock_guard<std::mutex> lock(mutex);
  EXPECT_EQ(seen, (std::vector<int>{0, 100, 4, 5}));
}

TEST(WorkerQueue, AnExceptionIsReportedAndTheLoopGoesOn) {
  std::atomic<int> handled{0};
  std::mutex mutex;
  std::vector<std::string> errors;
  std::promise<void> done;
  WorkerQueue<int> queue(
      {"worker", 10, 0},
      [&](int& i) {
        if (i == 1) throw std::runtime_error("bad frame");
        if (i == 2) throw 42;  // not even a std::exception
        if (++handled == 2) done.set_value();
      },
      [&](const std::string& what) {
        std::lock_guard<std::mutex> lock(mutex);
        errors.push_back(what);
      });
  for (int i : {0, 1, 2, 3}) queue.push(i);
  ASSERT_EQ(done.get_future().wait_for(5s), std::future_status::ready);
  queue.stop();
  EXPECT_EQ(queue.errors(), 2u);
  std::lock_guard<std::mutex> lock(mutex);
  ASSERT_EQ(errors.size(), 2u);
  EXPECT_EQ(errors[0], "worker: bad frame");
  EXPECT_EQ(errors[1], "worker: unknown exception");
}

// Waits until pred() holds or 5 s pass.
template <typename Pred>
bool eventually(Pred pred) {
  const auto deadline = std::chrono::steady_clock::now() + 5s;
  while (!pred()) {
    if (std::chrono::steady_clock::now() > deadline) return false;
    std::this_thread::sleep_for(5ms);
  }
  return true;
}

TEST(WorkerQueue, IdleHandlerRunsOnceAfterTheStreamGoesQuiet) {
  std::atomic<int> idles{0};
  std::atomic<int> handled{0};
  WorkerQueue<int> queue(
      {"test", 10, 0.05}, [&](int&) { ++handled; }, [](const std::string&) {}, [&] { ++idles; });
  std::this_thread::sleep_for(200ms);
  EXPECT_EQ(idles.load(), 0) << "idle before any item";
  queue.push(1);
  ASSERT_TRUE(eventually([&] { return idles.load() == 1; }));
  std::this_thread::sleep_for(300ms);  // several more timeouts pass
  EXPECT_EQ(idles.load(), 1) << "once per quiet period, not every timeout";
  queue.push(2);
  ASSERT_TRUE(eventually([&] { return idles.load() == 2; }));
  EXPECT_EQ(handled.load(), 2);
}

TEST(WorkerQueue, StopDiscardsWaitingItemsAndJoinsAfterTheCurrentOne) {
  Gate gate;
  std::atomic<int> handled{0};
  auto release = gate.release.get_future().share();
  WorkerQueue<int> queue(
      {"test", 10, 0},
      [&](int& i) {
        if (i == 0) {
          gate.entered.set_value();
          release.wait();
        }
        ++handled;
      },
      [](const std::string&) {});
  queue.push(0);
  ASSERT_EQ(gate.entered.get_future().wait_for(5s), std::future_status::ready);
  for (int i = 1; i < 5; ++i) queue.push(i);
  std::thread releaser([&] {
    std::this_thread::sleep_for(50ms);
    gate.release.set_value();
  });
  queue.stop();
  releaser.join();
  EXPECT_EQ(handled.load(), 1);
  EXPECT_FALSE(queue.push(7)) << "a stopped queue takes nothing";
  queue.stop();  // idempotent
}

TEST(WorkerQueue, ClearForgetsWaitingItems) {
  Gate gate;
  std::atomic<int> handled{0};
  std::promise<void> done;
  auto release = gate.release.get_future().share();
  WorkerQueue<int> queue(
      {"test", 10, 0},
      [&](int& i) {
        if (i == 0) {
          gate.entered.set_value();
          release.wait();
        }
        ++handled;
        if (i == 9) done.set_value();
      },
      [](const std::string&) {});
  queue.push(0);
  ASSERT_EQ(gate.entered.get_future().wait_for(5s), std::future_status::ready);
  queue.push(1);
  queue.push(2);
  queue.clear();
  EXPECT_EQ(queue.size(), 0u);
  queue.push(9);
  gate.release.set_value();
  ASSERT_EQ(done.get_future().wait_for(5s), std::future_status::ready);
  EXPECT_EQ(handled.load(), 2);
}

}  // namespace
}  // namespace carve
