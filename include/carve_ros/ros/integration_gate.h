#pragma once

#include <chrono>
#include <condition_variable>
#include <cstdint>
#include <mutex>
#include <optional>

namespace carve_ros {

// When OctomapNodelet's worker may start integrating a cloud: shortly after the window the cloud
// belongs to is out. CarveNodelet publishes a window's clouds back to back and its `window`
// message after them (carve_ros/Window, frame_stamps = the window's frames), and other
// subscribers are still receiving those ~10 MB clouds for a while after; integrating meanwhile
// takes the cores from that burst. So the worker holds a cloud until a `window` message lists a
// frame at or after its stamp and `delay_s` has passed since that message, and never longer than
// `max_hold_s` after its transform arrived: the map is at most one window (or max_hold_s) behind,
// and the worker's queue keeps every cloud in order meanwhile. ROS-free: the nodelet feeds it
// the window messages and calls wait() on its worker thread.
//
// Until the first window message, and always with max_hold_s == 0, nothing is held (a cloud
// source other than CarveNodelet has no window to wait for).
class IntegrationGate {
 public:
  using Clock = std::chrono::steady_clock;
  enum class Release {
    kNotHeld,   // its window was already out (or the gate is inactive): no wait
    kWindow,    // its window's message came (and delay_s passed) while it waited
    kTimeout,   // max_hold_s passed since it was ready
    kFlushed,   // flush(): the worker's queue is full, or a reset
    kShutdown,  // shutdown()
  };

  IntegrationGate(double max_hold_s, double delay_s);
  IntegrationGate(const IntegrationGate&) = delete;
  IntegrationGate& operator=(const IntegrationGate&) = delete;

  // A `window` message: every frame up to `last_stamp_ns` (its newest frame) has been published.
  // `new_chain` (Window.map_reset): stamps may have jumped back, the older ones no longer count,
  // and the message comes before the window's clouds: they go once the cloud of its newest
  // frame has come (cloudReady), the end of that burst.
  void windowOut(std::int64_t last_stamp_ns, bool new_chain);
  // A cloud's transform is there (it is about to be queued for the worker).
  void cloudReady(std::int64_t stamp_ns);
  // Blocks until the cloud stamped `stamp_ns`, whose transform was there at `ready_at`, may be
  // integrated; says why it may.
  Release wait(std::int64_t stamp_ns, Clock::time_point ready_at);
  // Releases the cloud that waits now, or the next one to wait if none does (the worker may be
  // just about to); the clouds after it are held as usual.
  void flush();
  // Releases everything, now and later.
  void shutdown();

 private:
  const Clock::duration max_hold_, delay_;
  const bool active_;
  std::mutex mutex_;
  std::condition_variable cv_;
  bool seen_window_ = false;
  std::int64_t released_through_ns_ = 0;              // newest frame of the newest window out
  Clock::time_point released_at_;                     // when it went out + delay_s
  std::optional<std::int64_t> announced_through_ns_;  // a new chain's window, its clouds to come
  std::uint64_t flushes_ = 0, flushes_used_ = 0;      // flush() calls, and those a wait() consumed
  bool shut_down_ = false;
};

}  // namespace carve_ros
