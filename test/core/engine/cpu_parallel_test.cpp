#include "carve_ros/core/engine/cpu_parallel.h"

#include <gtest/gtest.h>

#include <atomic>
#include <mutex>
#include <set>
#include <stdexcept>
#include <thread>

#include "carve_ros/core/engine/cpu_runtime.h"

namespace carve::engine {
namespace {

TEST(ParallelWorkers, RunsOncePerWorkerOnDistinctThreads) {
  const CpuThreadsScope threads(3);
  std::mutex mutex;
  std::set<int64_t> indices;
  std::set<std::thread::id> ids;
  int64_t seen_workers = 0;
  parallelWorkers(8, [&](int64_t worker, int64_t workers) {
    const std::lock_guard<std::mutex> lock(mutex);
    indices.insert(worker);
    ids.insert(std::this_thread::get_id());
    seen_workers = workers;
  });
  EXPECT_EQ(seen_workers, 3);
  EXPECT_EQ(indices, (std::set<int64_t>{0, 1, 2}));
  EXPECT_EQ(ids.size(), 3U);
}

TEST(ParallelWorkers, NeverMoreWorkersThanAskedFor) {
  const CpuThreadsScope threads(3);
  std::atomic<int> calls{0};
  parallelWorkers(2, [&](int64_t, int64_t workers) {
    EXPECT_EQ(workers, 2);
    ++calls;
  });
  EXPECT_EQ(calls.load(), 2);
}

TEST(ParallelWorkers, NestedCallsRunOnTheirWorker) {
  const CpuThreadsScope threads(2);
  std::atomic<int> inner{0};
  parallelWorkers(2, [&](int64_t, int64_t) {
    parallelWorkers(4, [&](int64_t worker, int64_t workers) {
      EXPECT_EQ(worker, 0);
      EXPECT_EQ(workers, 1);
      ++inner;
    });
  });
  EXPECT_EQ(inner.load(), 2);
}

TEST(ParallelWorkers, RethrowsAWorkersException) {
  const CpuThreadsScope threads(2);
  EXPECT_THROW(parallelWorkers(2,
                               [](int64_t worker, int64_t) {
                                 if (worker == 1) throw std::runtime_error("worker 1 failed");
                               }),
               std::runtime_error);
}

}  // namespace
}  // namespace carve::engine
