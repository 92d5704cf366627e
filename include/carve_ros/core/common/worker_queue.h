#pragma once

#include <chrono>
#include <condition_variable>
#include <cstdint>
#include <deque>
#include <functional>
#include <mutex>
#include <string>
#include <thread>
#include <utility>

#include "carve_ros/core/common/thread_priority.h"

namespace carve {

// The one producer -> worker hand-off both nodelets use: a bounded drop-oldest queue, one
// worker thread, an exception-guarded loop, and stop/join. A ROS callback must never block on
// the engine or the map, and no exception may leave a thread (it would std::terminate the whole
// nodelet manager), so every call of the handler is caught, counted and reported here.
//
// Items pushed with `keep` (resets, control requests) are never dropped for space: the oldest
// ordinary item goes instead. The optional idle handler runs once when the queue has stayed
// empty for `idle_timeout` after at least one item (a camera that went quiet, the end of a bag).
template <typename T>
class WorkerQueue {
 public:
  struct Options {
    std::string name;           // for error messages: "CarveNodelet worker"
    std::size_t capacity = 4;   // ordinary items waiting; the oldest is dropped beyond
    double idle_timeout_s = 0;  // 0: no idle handler
    int nice = 0;               // the worker thread's CPU priority (setThreadNice): 0 unchanged
  };
  using Handler = std::function<void(T&)>;
  using IdleHandler = std::function<void()>;
  using ErrorHandler = std::function<void(const std::string& what)>;

  WorkerQueue(Options options, Handler handler, ErrorHandler on_error, IdleHandler on_idle = {})
      : options_(std::move(options)),
        handler_(std::move(handler)),
        on_error_(std::move(on_error)),
        on_idle_(std::move(on_idle)) {
    if (options_.capacity < 1) options_.capacity = 1;
    thread_ = std::thread([this] { loop(); });
  }
  ~WorkerQueue() { stop(); }
  WorkerQueue(const WorkerQueue&) = delete;
  WorkerQueue& operator=(const WorkerQueue&) = delete;

  // Returns false when an older item had to be dropped to make room (or the queue is stopped).
  bool push(T item, bool keep = false) {
    bool dropped = false;
    {
      std::lock_guard<std::mutex> lock(mutex_);
      if (stop_) return false;
      if (!keep && ordinary_ >= options_.capacity) {
        for (auto it = items_.begin(); it != items_.end(); ++it) {
          if (!it->keep) {
            items_.erase(it);
            --ordinary_;
            ++dropped_;
            dropped = true;
            break;
          }
        }
      }
      items_.push_back(Slot{std::move(item), keep});
      if (!keep) ++ordinary_;
    }
    cv_.notify_one();
    return !dropped;
  }

  // Forgets every waiting item (the one being handled finishes).
  void clear() {
    std::lock_guard<std::mutex> lock(mutex_);
    items_.clear();
    ordinary_ = 0;
  }

  // No new items; the item in progress finishes, waiting ones are discarded; joins. Idempotent.
  void stop() {
    {
      std::lock_guard<std::mutex> lock(mutex_);
      stop_ = true;
      items_.clear();
      ordinary_ = 0;
    }
    cv_.notify_all();
    if (thread_.joinable() && thread_.get_id() != std::this_thread::get_id()) thread_.join();
  }

  std::size_t size() const {
    std::lock_guard<std::mutex> lock(mutex_);
    return items_.size();
  }
  std::uint64_t dropped() const {
    std::lock_guard<std::mutex> lock(mutex_);
    return dropped_;
  }
  std::uint64_t errors() const {
    std::lock_guard<std::mutex> lock(mutex_);
    return errors_;
  }
  std::uint64_t handled() const {
    std::lock_guard<std::mutex> lock(mutex_);
    return handled_;
  }

 private:
  struct Slot {
    T item;
    bool keep = false;
  };

  void loop() {
    if (options_.nice > 0) {
      const std::string why = setThreadNice(options_.nice);
      try {
        if (!why.empty() && on_error_) on_error_(options_.name + ": " + why);
      } catch (...) {  // as in guarded(): the reporter must not end the thread
      }
    }
    bool idle_pending = false;  // an item was handled since the last idle call
    while (true) {
      Slot slot;
      bool idle = false;
      {
        std::unique_lock<std::mutex> lock(mutex_);
        const auto ready = [this] { return stop_ || !items_.empty(); };
        if (on_idle_ && idle_pending && options_.idle_timeout_s > 0) {
          idle = !cv_.wait_for(lock, std::chrono::duration<double>(options_.idle_timeout_s), ready);
        } else {
          cv_.wait(lock, ready);
        }
        if (stop_) return;
        if (!idle) {
          slot = std::move(items_.front());
          items_.pop_front();
          if (!slot.keep) --ordinary_;
        }
      }
      if (idle) {
        idle_pending = false;
        guarded([this] { on_idle_(); });
      } else {
        idle_pending = true;
        guarded([this, &slot] { handler_(slot.item); });
        std::lock_guard<std::mutex> lock(mutex_);
        ++handled_;
      }
    }
  }

  // The thread boundary: nothing escapes, everything is counted and reported.
  template <typename Fn>
  void guarded(Fn&& fn) {
    std::string what;
    try {
      fn();
      return;
    } catch (const std::exception& e) {
      what = e.what();
    } catch (...) {
      what = "unknown exception";
    }
    {
      std::lock_guard<std::mutex> lock(mutex_);
      ++errors_;
    }
    try {
      if (on_error_) on_error_(options_.name + ": " + what);
    } catch (...) {  // a failing reporter must not end the thread either
    }
  }

  Options options_;
  Handler handler_;
  ErrorHandler on_error_;
  IdleHandler on_idle_;

  mutable std::mutex mutex_;
  std::condition_variable cv_;
  std::deque<Slot> items_;
  std::size_t ordinary_ = 0;
  bool stop_ = false;
  std::uint64_t dropped_ = 0, errors_ = 0, handled_ = 0;
  std::thread thread_;  // last: started after everything it touches exists
};

}  // namespace carve
