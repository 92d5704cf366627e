#pragma once

#include <cstddef>
#include <cstdint>
#include <deque>
#include <mutex>
#include <optional>
#include <string>

#include "carve_ros/core/common/frame.h"

namespace carve::stream {

struct FrameBufferConfig {
  std::size_t capacity = 32;  // frames held at most; the oldest is dropped beyond this

  std::string validate() const;
};

// Bounded, thread-safe FIFO between a producer (camera callback) and the worker that runs the
// engine. When the worker falls behind, the oldest frame is dropped (fresh frames matter more
// to a robot than old ones) and counted.
class FrameBuffer {
 public:
  using Config = FrameBufferConfig;
  explicit FrameBuffer(const Config& config);

  // Returns true when a frame had to be dropped to make room.
  bool push(Frame frame);
  std::optional<Frame> pop();
  std::size_t size() const;
  std::uint64_t dropped() const;
  void clear();  // empties the buffer, keeps the drop count

 private:
  const Config config_;
  mutable std::mutex mutex_;
  std::deque<Frame> frames_;
  std::uint64_t dropped_ = 0;
};

}  // namespace carve::stream
