#include "carve_ros/core/engine/cpu_runtime.h"

#include <gtest/gtest.h>

#include <atomic>
#include <thread>

#include <ATen/Parallel.h>

#include "carve_ros/core/engine/cpu_parallel.h"

namespace carve::engine {
namespace {

TEST(CpuThreadsScope, SetsTheCallingThreadsCountAndRestoresIt) {
  const int before = at::get_num_threads();
  const int wanted = before == 3 ? 2 : 3;
  {
    CpuThreadsScope scope(wanted);
    EXPECT_EQ(at::get_num_threads(), wanted);
    // What the engine's kernels get: that many workers.
    std::atomic<int> workers{0};
    parallelWorkers(100, [&](int64_t, int64_t) { ++workers; });
    EXPECT_EQ(workers.load(), wanted);
  }
  EXPECT_EQ(at::get_num_threads(), before);
}

TEST(CpuThreadsScope, LeavesOtherThreadsAlone) {
  int other_before = 0, other_during = 0;
  std::thread([&] { other_before = at::get_num_threads(); }).join();
  {
    CpuThreadsScope scope(other_before + 2);
    EXPECT_EQ(at::get_num_threads(), other_before + 2);
    std::thread([&] { other_during = at::get_num_threads(); }).join();
  }
  EXPECT_EQ(other_during, other_before);
}

TEST(CpuThreadsScope, ZeroChangesNothing) {
  const int before = at::get_num_threads();
  {
    CpuThreadsScope scope(0);
    EXPECT_EQ(at::get_num_threads(), before);
  }
  EXPECT_EQ(at::get_num_threads(), before);
}

}  // namespace
}  // namespace carve::engine
