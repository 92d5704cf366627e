#include "carve_ros/core/stream/window_scheduler.h"

#include <gtest/gtest.h>

#include "carve_ros/core/common/error.h"
#include "carve_ros/core/stream/frame_buffer.h"

namespace carve::stream {
namespace {

Frame frameAt(int i) {
  Frame f;
  f.index = i;
  return f;
}

std::vector<std::int64_t> indices(const Window& w) {
  std::vector<std::int64_t> out;
  for (const auto& f : w.frames) out.push_back(f.index);
  return out;
}

class SchedulerSizes : public ::testing::TestWithParam<std::pair<int, int>> {};

TEST_P(SchedulerSizes, WindowsShareKFramesAndFlushTakesTheTail) {
  const auto [n, k] = GetParam();
  WindowScheduler scheduler({n, k});
  std::vector<Window> windows;
  const int total = 3 * n + 1;
  for (int i = 0; i < total; ++i) {
    if (auto w = scheduler.push(frameAt(i))) windows.push_back(*w);
  }
  // First window N new frames, then N-K new per window.
  const int expected = 1 + (total - n) / (n - k);
  ASSERT_EQ(static_cast<int>(windows.size()), expected);
  for (std::size_t j = 0; j < windows.size(); ++j) {
    const Window& w = windows[j];
    EXPECT_EQ(w.id, static_cast<int>(j));
    EXPECT_EQ(static_cast<int>(w.frames.size()), n);
    EXPECT_EQ(w.num_shared, j == 0 ? 0 : k);
    EXPECT_EQ(w.keyframe_ids, indices(w));  // every frame pushed is a keyframe here
    const std::int64_t start = j == 0 ? 0 : static_cast<std::int64_t>(n + (j - 1) * (n - k) - k);
    for (int i = 0; i < n; ++i) EXPECT_EQ(w.frames[i].index, start + i);
    if (j > 0) {
      // The shared frames are the previous window's last K.
      for (int i = 0; i < k; ++i) {
        EXPECT_EQ(w.frames[i].index, windows[j - 1].frames[n - k + i].index);
      }
    }
  }
  const int covered = n + (expected - 1) * (n - k);
  auto tail = scheduler.flush();
  if (covered == total) {
    EXPECT_FALSE(tail.has_value());
  } else {
    ASSERT_TRUE(tail.has_value());
    EXPECT_TRUE(tail->is_flush);
    EXPECT_EQ(tail->num_shared, k);
    EXPECT_EQ(static_cast<int>(tail->frames.size()), k + total - covered);
    EXPECT_EQ(tail->frames.back().index, total - 1);
  }
  EXPECT_FALSE(scheduler.flush().has_value());
}

INSTANTIATE_TEST_SUITE_P(GpuCpuAndOdd, SchedulerSizes,
                         ::testing::Values(std::make_pair(16, 4), std::make_pair(8, 2),
                                           std::make_pair(5, 1), std::make_pair(3, 2)));

TEST(WindowScheduler, RollbackReusesTheAnchoredFrames) {
  WindowScheduler scheduler({4, 2});
  std::vector<Window> windows;
  for (int i = 0; i < 6; ++i) {
    if (auto w = scheduler.push(frameAt(i))) windows.push_back(*w);
  }
  ASSERT_EQ(windows.size(), 2u);   // [0..3], [2..5]
  scheduler.rollback(windows[1]);  // window [2..5] rejected: 4, 5 are not anchored
  EXPECT_EQ(scheduler.nextSharedIds(), (std::vector<std::int64_t>{2, 3}));
  std::optional<Window> next;
  for (int i = 6; i < 8; ++i) next = scheduler.push(frameAt(i));
  ASSERT_TRUE(next.has_value());
  EXPECT_EQ(indices(*next), (std::vector<std::int64_t>{2, 3, 6, 7}));
  EXPECT_EQ(next->num_shared, 2);
}

TEST(WindowScheduler, RestartDropsTheSharedFramesAndKeepsTheNewestAsPending) {
  WindowScheduler scheduler({5, 2});
  std::vector<Window> windows;
  for (int i = 0; i < 8; ++i) {
    if (auto w = scheduler.push(frameAt(i))) windows.push_back(*w);
  }
  ASSERT_EQ(windows.size(), 2u);  // [0..4], [3..7]
  scheduler.restart(windows[1]);  // stale 3, 4 dropped; the newest new frames 6, 7 wait
  EXPECT_TRUE(scheduler.nextSharedIds().empty());
  EXPECT_EQ(scheduler.pendingNew(), 2u);
  std::optional<Window> next;
  for (int i = 8; i < 11; ++i) {
    EXPECT_FALSE(next.has_value());
    next = scheduler.push(frameAt(i));
  }
  ASSERT_TRUE(next.has_value());  // same cadence: a window every window_size - overlap frames
  EXPECT_EQ(indices(*next), (std::vector<std::int64_t>{6, 7, 8, 9, 10}));
  EXPECT_EQ(next->keyframe_ids, (std::vector<std::int64_t>{6, 7, 8, 9, 10}));
  EXPECT_EQ(next->num_shared, 0);
  // After the restarted window the chain shares as usual.
  EXPECT_EQ(scheduler.nextSharedIds(), (std::vector<std::int64_t>{9, 10}));
  // A window with a single new frame keeps just that one.
  WindowScheduler tail_scheduler({4, 3});
  std::optional<Window> w;
  for (int i = 0; i < 5; ++i) w = tail_scheduler.push(frameAt(i));
  ASSERT_TRUE(w.has_value());  // [1..4]: 3 shared, 1 new
  ASSERT_EQ(w->num_shared, 3);
  tail_scheduler.restart(*w);
  EXPECT_EQ(tail_scheduler.pendingNew(), 1u);
  const auto flushed = tail_scheduler.flush();
  ASSERT_TRUE(flushed.has_value());
  EXPECT_EQ(indices(*flushed), (std::vector<std::int64_t>{4}));
}

TEST(WindowScheduler, ShortSequenceFlushesOneWindowAndDefaultsValidate) {
  WindowScheduler scheduler(WindowSchedulerConfig::gpuDefaults());
  for (int i = 0; i < 5; ++i) EXPECT_FALSE(scheduler.push(frameAt(i)).has_value());
  const auto tail = scheduler.flush();
  ASSERT_TRUE(tail.has_value());
  EXPECT_EQ(tail->num_shared, 0);
  EXPECT_EQ(tail->frames.size(), 5u);
  EXPECT_TRUE(WindowSchedulerConfig::cpuDefaults().validate().empty());
  EXPECT_EQ(WindowSchedulerConfig::cpuDefaults().window_size, 8);
  EXPECT_FALSE(WindowSchedulerConfig({4, 4}).validate().empty());
  EXPECT_THROW(WindowScheduler({4, 0}), Error);
}

TEST(FrameBuffer, DropsOldestAndCounts) {
  FrameBuffer buffer({3});
  for (int i = 0; i < 5; ++i) EXPECT_EQ(buffer.push(frameAt(i)), i >= 3);
  EXPECT_EQ(buffer.size(), 3u);
  EXPECT_EQ(buffer.dropped(), 2u);
  EXPECT_EQ(buffer.pop()->index, 2);
  EXPECT_EQ(buffer.pop()->index, 3);
  EXPECT_EQ(buffer.pop()->index, 4);
  EXPECT_FALSE(buffer.pop().has_value());
  EXPECT_THROW(FrameBuffer({0}), Error);
}

}  // namespace
}  // namespace carve::stream
