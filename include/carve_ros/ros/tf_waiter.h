#pragma once

#include <cstddef>
#include <functional>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <string>

#include <geometry_msgs/TransformStamped.h>
#include <ros/ros.h>
#include <tf2_ros/buffer.h>

namespace carve_ros {

// Waits for a transform at a message's stamp without blocking anyone: tf2's transformable-request
// callback (what tf2_ros::MessageFilter uses), with the exact stamp (no tolerance beyond it, so a
// message is handled as soon as its transform exists) and bounded twice — a request waits at most
// `timeout_s` (wall time) and at most `max_waiting` requests wait (the oldest gives way).
// MessageFilter has neither bound in ROS 1; its tolerance makes every message wait that long
// past its stamp, and the last messages of a bag forever.
class TfWaiter {
 public:
  using Ready = std::function<void(const geometry_msgs::TransformStamped& target_from_source)>;
  using Missing = std::function<void(const std::string& why)>;

  struct Request {
    std::string target, source;
    ros::Time stamp;
    Ready ready;      // the transform target <- source at `stamp`
    Missing missing;  // why there is none ("map -> camera at 12.3: not within 0.5 s")
  };

  // Expiry runs on a wall timer of `nh` (a paused bag clock must not hold messages).
  TfWaiter(ros::NodeHandle& nh, std::shared_ptr<tf2_ros::Buffer> buffer, double timeout_s,
           std::size_t max_waiting);
  ~TfWaiter();
  TfWaiter(const TfWaiter&) = delete;
  TfWaiter& operator=(const TfWaiter&) = delete;

  // Exactly one of the request's callbacks runs: at once on this thread when the transform is
  // there (or can never be), later on the TF listener's thread or the timer's. An exception from
  // `ready` is passed to `missing`; nothing escapes into TF's or roscpp's threads.
  void wait(Request request);
  // Cancels what waits (no callback for it); none runs after this returns.
  void shutdown();
  std::size_t numWaiting() const;

 private:
  struct Waiting {
    Request request;
    ros::WallTime deadline;
  };
  void onTransformable(tf2::TransformableRequestHandle handle, tf2::TransformableResult result);
  void expire();
  void deliver(Request& request);
  static void fail(const Request& request, const std::string& why);

  std::shared_ptr<tf2_ros::Buffer> buffer_;
  const double timeout_s_;
  const std::size_t max_waiting_;
  ros::WallTimer expiry_timer_;

  mutable std::mutex mutex_;  // everything below; never held while calling out
  bool shut_down_ = false;
  std::optional<tf2::TransformableCallbackHandle> callback_;
  std::map<tf2::TransformableRequestHandle, Waiting> waiting_;  // handles grow: oldest first
};

}  // namespace carve_ros
