#include "carve_ros/core/stream/frame_buffer.h"

#include "carve_ros/core/common/error.h"

namespace carve::stream {

std::string FrameBufferConfig::validate() const {
  if (capacity < 1) return "capacity must be >= 1, got 0";
  return {};
}

FrameBuffer::FrameBuffer(const Config& config) : config_(config) {
  if (const std::string err = config_.validate(); !err.empty()) {
    throw Error("FrameBufferConfig: " + err);
  }
}

bool FrameBuffer::push(Frame frame) {
  std::lock_guard<std::mutex> lock(mutex_);
  bool dropped = false;
  while (frames_.size() >= config_.capacity) {
    frames_.pop_front();
    ++dropped_;
    dropped = true;
  }
  frames_.push_back(std::move(frame));
  return dropped;
}

std::optional<Frame> FrameBuffer::pop() {
  std::lock_guard<std::mutex> lock(mutex_);
  if (frames_.empty()) return std::nullopt;
  Frame frame = std::move(frames_.front());
  frames_.pop_front();
  return frame;
}

std::size_t FrameBuffer::size() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return frames_.size();
}

std::uint64_t FrameBuffer::dropped() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return dropped_;
}

void FrameBuffer::clear() {
  std::lock_guard<std::mutex> lock(mutex_);
  frames_.clear();
}

}  // namespace carve::stream
