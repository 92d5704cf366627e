#pragma once

#include <atomic>
#include <functional>
#include <string>

#include "carve_ros/core/common/error.h"

namespace carve::engine {

// Lets another thread abandon a forward. A CPU forward of VGGT-1B takes many seconds and cannot
// be interrupted inside a kernel, so the network checks this token between its blocks (encoder
// and aggregator blocks, DPT chunks and stages, camera-head iterations): the forward then throws
// carve::Cancelled within one block's time. The flag stays set until clear(), so a forward that
// starts after cancel() throws at its first check too (no race between "stop" and "start").
// Torch-free and cheap: a check is one relaxed atomic load.
class CancelToken {
 public:
  // Called at every check point before the flag is read, with the stage and its index; for tests
  // (to cancel at a known point) and progress reports. Set it while no forward runs.
  using Hook = std::function<void(const char* stage, int index)>;

  void cancel() noexcept { cancelled_.store(true, std::memory_order_relaxed); }
  void clear() noexcept { cancelled_.store(false, std::memory_order_relaxed); }
  bool cancelled() const noexcept { return cancelled_.load(std::memory_order_relaxed); }
  void setHook(Hook hook) { hook_ = std::move(hook); }

  // Throws carve::Cancelled "forward cancelled before <stage> <index>" once cancel() was called.
  void check(const char* stage, int index = -1) const {
    if (hook_) hook_(stage, index);
    if (cancelled()) throwCancelled(stage, index);
  }

 private:
  [[noreturn]] static void throwCancelled(const char* stage, int index) {
    throw Cancelled(std::string("forward cancelled before ") + stage +
                    (index >= 0 ? " " + std::to_string(index) : std::string()));
  }

  std::atomic<bool> cancelled_{false};
  Hook hook_;
};

// The check the network modules make: a module without a token (the default) never cancels.
inline void checkCancel(const CancelToken* token, const char* stage, int index = -1) {
  if (token != nullptr) token->check(stage, index);
}

}  // namespace carve::engine
