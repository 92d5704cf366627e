#include "carve_ros/ros/integration_gate.h"

#include <algorithm>
#include <limits>

namespace carve_ros {
namespace {
IntegrationGate::Clock::duration toDuration(double s) {
  return std::chrono::duration_cast<IntegrationGate::Clock::duration>(
      std::chrono::duration<double>(std::max(0.0, s)));
}
}  // namespace

IntegrationGate::IntegrationGate(double max_hold_s, double delay_s)
    : max_hold_(toDuration(max_hold_s)), delay_(toDuration(delay_s)), active_(max_hold_s > 0) {}

void IntegrationGate::windowOut(std::int64_t last_stamp_ns, bool new_chain) {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    if (new_chain) {
      // Nothing of the new chain is out yet; the old chain's stamps no longer mean anything.
      seen_window_ = true;
      released_through_ns_ = std::numeric_limits<std::int64_t>::min();
      announced_through_ns_ = last_stamp_ns;
    } else if (!seen_window_ || last_stamp_ns > released_through_ns_) {
      seen_window_ = true;
      released_through_ns_ = last_stamp_ns;
      released_at_ = Clock::now() + delay_;
      announced_through_ns_.reset();
    } else {
      return;  // an older window: nothing new is out
    }
  }
  cv_.notify_all();
}

void IntegrationGate::cloudReady(std::int64_t stamp_ns) {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    if (!announced_through_ns_ || stamp_ns < *announced_through_ns_) return;
    released_through_ns_ = *announced_through_ns_;
    released_at_ = Clock::now() + delay_;
    announced_through_ns_.reset();
  }
  cv_.notify_all();
}

IntegrationGate::Release IntegrationGate::wait(std::int64_t stamp_ns, Clock::time_point ready_at) {
  std::unique_lock<std::mutex> lock(mutex_);
  if (shut_down_ || !active_ || !seen_window_) {
    flushes_used_ = flushes_;
    return Release::kNotHeld;
  }
  const Clock::time_point deadline = ready_at + max_hold_;
  bool held = false;
  while (true) {
    // A flush that came before this call counts too: the worker may not have been waiting yet.
    const bool flushed = flushes_ != flushes_used_;
    flushes_used_ = flushes_;
    if (shut_down_) return Release::kShutdown;
    const Clock::time_point now = Clock::now();
    const bool out = stamp_ns <= released_through_ns_;
    if (out && now >= released_at_) return held ? Release::kWindow : Release::kNotHeld;
    if (flushed) return Release::kFlushed;
    if (now >= deadline) return Release::kTimeout;
    held = true;
    cv_.wait_until(lock, out ? std::min(deadline, released_at_) : deadline);
  }
}

void IntegrationGate::flush() {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    ++flushes_;
  }
  cv_.notify_all();
}

void IntegrationGate::shutdown() {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    shut_down_ = true;
  }
  cv_.notify_all();
}

}  // namespace carve_ros
