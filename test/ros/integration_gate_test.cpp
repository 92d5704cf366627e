#include "carve_ros/ros/integration_gate.h"

#include <gtest/gtest.h>

#include <chrono>
#include <future>

namespace carve_ros {
namespace {

using Release = IntegrationGate::Release;
using Clock = IntegrationGate::Clock;
using namespace std::chrono_literals;

constexpr double kLongHoldS = 30.0;  // a hold that cannot end by itself during a test

// The worker's side: wait() on its own thread, as OctomapNodelet's worker does.
std::future<Release> waitAsync(IntegrationGate& gate, std::int64_t stamp_ns) {
  const Clock::time_point ready_at = Clock::now();
  return std::async(std::launch::async,
                    [&gate, stamp_ns, ready_at] { return gate.wait(stamp_ns, ready_at); });
}

bool stillWaiting(std::future<Release>& release) {
  return release.wait_for(100ms) == std::future_status::timeout;
}

TEST(IntegrationGateTest, HoldsNothingBeforeTheFirstWindowOrWithAZeroHold) {
  IntegrationGate gate(kLongHoldS, /*delay_s=*/0.0);
  EXPECT_EQ(gate.wait(100, Clock::now()), Release::kNotHeld)
      << "no window message yet: the clouds may come from something other than CarveNodelet";
  IntegrationGate off(0.0, /*delay_s=*/0.0);
  off.windowOut(10, /*new_chain=*/false);
  EXPECT_EQ(off.wait(100, Clock::now()), Release::kNotHeld);
}

TEST(IntegrationGateTest, ACloudWhoseWindowIsOutPassesAtOnce) {
  IntegrationGate gate(kLongHoldS, /*delay_s=*/0.0);
  gate.windowOut(10, false);
  EXPECT_EQ(gate.wait(5, Clock::now()), Release::kNotHeld);
  EXPECT_EQ(gate.wait(10, Clock::now()), Release::kNotHeld) << "the window's own last frame";
}

TEST(IntegrationGateTest, ALaterCloudWaitsForAWindowThatListsItsStamp) {
  IntegrationGate gate(kLongHoldS, /*delay_s=*/0.0);
  gate.windowOut(10, false);
  auto release = waitAsync(gate, 20);
  EXPECT_TRUE(stillWaiting(release)) << "its window is still being published";
  gate.windowOut(15, false);
  EXPECT_TRUE(stillWaiting(release)) << "a window that ends before the cloud does not release it";
  gate.windowOut(20, false);
  ASSERT_EQ(release.wait_for(5s), std::future_status::ready);
  EXPECT_EQ(release.get(), Release::kWindow);
}

TEST(IntegrationGateTest, AWindowSCloudsGoTheDelayAfterItsMessage) {
  IntegrationGate gate(kLongHoldS, /*delay_s=*/0.5);
  gate.windowOut(10, false);
  auto release = waitAsync(gate, 20);
  gate.windowOut(20, false);
  const Clock::time_point out_at = Clock::now();
  ASSERT_EQ(release.wait_for(5s), std::future_status::ready);
  EXPECT_EQ(release.get(), Release::kWindow);
  EXPECT_GE(Clock::now() - out_at, 400ms) << "the other subscribers still receive the clouds";
  EXPECT_EQ(gate.wait(15, Clock::now()), Release::kNotHeld) << "the delay is over for the rest";
}

TEST(IntegrationGateTest, NoCloudWaitsLongerThanTheHoldAfterItsTransformArrived) {
  IntegrationGate gate(0.05, /*delay_s=*/0.0);
  gate.windowOut(10, false);
  const Clock::time_point ready_at = Clock::now();
  EXPECT_EQ(gate.wait(20, ready_at), Release::kTimeout);
  EXPECT_GE(Clock::now() - ready_at, 50ms);
}

TEST(IntegrationGateTest, AWorkerThatIsBehindFindsTheHoldOverAlready) {
  IntegrationGate gate(0.5, /*delay_s=*/0.0);
  gate.windowOut(10, false);
  const Clock::time_point before = Clock::now();
  EXPECT_EQ(gate.wait(30, before - 1s), Release::kTimeout);
  EXPECT_LT(Clock::now() - before, 250ms) << "the hold counts from the transform, not from now";
}

TEST(IntegrationGateTest, FlushReleasesTheWaitingCloudOnly) {
  IntegrationGate gate(kLongHoldS, /*delay_s=*/0.0);
  gate.windowOut(10, false);
  auto first = waitAsync(gate, 20);
  EXPECT_TRUE(stillWaiting(first));
  gate.flush();
  ASSERT_EQ(first.wait_for(5s), std::future_status::ready);
  EXPECT_EQ(first.get(), Release::kFlushed);
  auto second = waitAsync(gate, 30);
  EXPECT_TRUE(stillWaiting(second)) << "a cloud after the flush is held as usual";
  gate.windowOut(30, false);
  EXPECT_EQ(second.get(), Release::kWindow);
}

TEST(IntegrationGateTest, AFlushBeforeTheWorkerWaitsReleasesItsNextCloud) {
  IntegrationGate gate(kLongHoldS, /*delay_s=*/0.0);
  gate.windowOut(10, false);
  gate.flush();  // the queue filled up while the worker was still integrating
  EXPECT_EQ(gate.wait(20, Clock::now()), Release::kFlushed);
  auto next = waitAsync(gate, 30);
  EXPECT_TRUE(stillWaiting(next)) << "one flush releases one cloud";
  gate.windowOut(30, false);
  EXPECT_EQ(next.get(), Release::kWindow);
}

TEST(IntegrationGateTest, AnOlderWindowReleasesNothingNew) {
  IntegrationGate gate(kLongHoldS, /*delay_s=*/0.0);
  gate.windowOut(100, false);
  gate.windowOut(3, false);
  EXPECT_EQ(gate.wait(90, Clock::now()), Release::kNotHeld);
  auto release = waitAsync(gate, 110);
  EXPECT_TRUE(stillWaiting(release));
  gate.windowOut(110, false);
  EXPECT_EQ(release.get(), Release::kWindow);
}

TEST(IntegrationGateTest, ANewChainSWindowGoesWhenItsLastCloudHasCome) {
  IntegrationGate gate(kLongHoldS, /*delay_s=*/0.0);
  gate.windowOut(100, false);
  // A bag loop: time jumped back, and the new chain's first window is announced before its
  // clouds (Window.map_reset).
  gate.windowOut(5, /*new_chain=*/true);
  gate.cloudReady(3);
  auto first = waitAsync(gate, 3);
  EXPECT_TRUE(stillWaiting(first)) << "the window's other clouds are still being published";
  gate.cloudReady(4);
  EXPECT_TRUE(stillWaiting(first));
  gate.cloudReady(5);  // its newest frame: the burst is over
  ASSERT_EQ(first.wait_for(5s), std::future_status::ready);
  EXPECT_EQ(first.get(), Release::kWindow);
  EXPECT_EQ(gate.wait(5, Clock::now()), Release::kNotHeld);
  auto later = waitAsync(gate, 50);
  EXPECT_TRUE(stillWaiting(later)) << "100 was the old chain's";
  gate.windowOut(60, false);
  EXPECT_EQ(later.get(), Release::kWindow);
}

TEST(IntegrationGateTest, ShutdownReleasesTheWaiterAndHoldsNothingAfter) {
  IntegrationGate gate(kLongHoldS, /*delay_s=*/0.0);
  gate.windowOut(10, false);
  auto release = waitAsync(gate, 20);
  EXPECT_TRUE(stillWaiting(release));
  gate.shutdown();
  ASSERT_EQ(release.wait_for(5s), std::future_status::ready);
  EXPECT_EQ(release.get(), Release::kShutdown);
  EXPECT_EQ(gate.wait(30, Clock::now()), Release::kNotHeld);
}

}  // namespace
}  // namespace carve_ros
