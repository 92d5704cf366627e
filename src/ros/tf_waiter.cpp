#include "carve_ros/ros/tf_waiter.h"

#include <algorithm>
#include <utility>
#include <vector>

namespace carve_ros {
namespace {

// tf2::BufferCore::addTransformableRequest's two special results.
constexpr tf2::TransformableRequestHandle kTransformableNow = 0;
constexpr tf2::TransformableRequestHandle kNeverTransformable = 0xffffffffffffffffULL;

std::string describe(const TfWaiter::Request& request) {
  return request.target + " -> " + request.source + " at " + std::to_string(request.stamp.toSec());
}

}  // namespace

TfWaiter::TfWaiter(ros::NodeHandle& nh, std::shared_ptr<tf2_ros::Buffer> buffer, double timeout_s,
                   std::size_t max_waiting)
    : buffer_(std::move(buffer)),
      timeout_s_(timeout_s),
      max_waiting_(std::max<std::size_t>(1, max_waiting)) {
  callback_ = buffer_->addTransformableCallback(
      [this](tf2::TransformableRequestHandle handle, const std::string&, const std::string&,
             ros::Time, tf2::TransformableResult result) { onTransformable(handle, result); });
  // A quarter of the timeout: a request is dropped at most 25 % late.
  const double period_s = std::clamp(timeout_s_ / 4.0, 0.01, 0.25);
  expiry_timer_ = nh.createWallTimer(ros::WallDuration(period_s),
                                     [this](const ros::WallTimerEvent&) { expire(); });
}

TfWaiter::~TfWaiter() { shutdown(); }

void TfWaiter::shutdown() {
  std::map<tf2::TransformableRequestHandle, Waiting> cancelled;
  {
    std::lock_guard<std::mutex> lock(mutex_);
    if (shut_down_) return;
    shut_down_ = true;
    cancelled.swap(waiting_);
  }
  expiry_timer_.stop();
  for (const auto& entry : cancelled) buffer_->cancelTransformableRequest(entry.first);
  // Blocks until a running callback has returned (tf2 holds its callbacks mutex while calling).
  if (callback_) buffer_->removeTransformableCallback(*callback_);
}

std::size_t TfWaiter::numWaiting() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return waiting_.size();
}

void TfWaiter::wait(Request request) {
  std::unique_lock<std::mutex> lock(mutex_);
  if (shut_down_) return;
  // Registered under our lock: a callback for this handle waits for it, then finds the entry.
  const tf2::TransformableRequestHandle handle =
      buffer_->addTransformableRequest(*callback_, request.target, request.source, request.stamp);
  if (handle == kNeverTransformable) {
    lock.unlock();
    fail(request, describe(request) + ": older than the TF buffer");
    return;
  }
  if (handle == kTransformableNow) {
    lock.unlock();
    deliver(request);
    return;
  }
  std::optional<Request> pushed_out;
  if (waiting_.size() >= max_waiting_) {
    buffer_->cancelTransformableRequest(waiting_.begin()->first);
    pushed_out = std::move(waiting_.begin()->second.request);
    waiting_.erase(waiting_.begin());
  }
  waiting_.emplace(
      handle, Waiting{std::move(request), ros::WallTime::now() + ros::WallDuration(timeout_s_)});
  lock.unlock();
  if (pushed_out) {
    fail(*pushed_out, describe(*pushed_out) + ": more than " + std::to_string(max_waiting_) +
                          " messages waiting for TF");
  }
}

void TfWaiter::onTransformable(tf2::TransformableRequestHandle handle,
                               tf2::TransformableResult result) {
  // Runs on the TF listener's thread: nothing may escape.
  std::optional<Request> request;
  {
    std::lock_guard<std::mutex> lock(mutex_);
    const auto it = waiting_.find(handle);
    if (it == waiting_.end() || shut_down_) return;
    request = std::move(it->second.request);
    waiting_.erase(it);
  }
  if (result == tf2::TransformAvailable) {
    deliver(*request);
  } else {
    fail(*request, describe(*request) + ": no transform (TF moved past the stamp)");
  }
}

void TfWaiter::expire() {
  std::vector<Request> expired;
  {
    std::lock_guard<std::mutex> lock(mutex_);
    if (shut_down_) return;
    const ros::WallTime now = ros::WallTime::now();
    for (auto it = waiting_.begin(); it != waiting_.end();) {
      if (it->second.deadline < now) {
        buffer_->cancelTransformableRequest(it->first);
        expired.push_back(std::move(it->second.request));
        it = waiting_.erase(it);
      } else {
        ++it;
      }
    }
  }
  for (const auto& request : expired) {
    fail(request,
         describe(request) + ": not within tf_timeout_s " + std::to_string(timeout_s_) + " s");
  }
}

void TfWaiter::deliver(Request& request) {
  try {
    request.ready(buffer_->lookupTransform(request.target, request.source, request.stamp));
  } catch (const std::exception& e) {
    fail(request, describe(request) + ": " + e.what());
  } catch (...) {
    fail(request, describe(request) + ": unknown exception");
  }
}

void TfWaiter::fail(const Request& request, const std::string& why) {
  try {
    if (request.missing) request.missing(why);
  } catch (...) {
    // The owner's reporting failed; there is no one left to tell, and TF's thread must live.
  }
}

}  // namespace carve_ros
