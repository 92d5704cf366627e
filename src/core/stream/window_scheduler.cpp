#include "carve_ros/core/stream/window_scheduler.h"

#include <algorithm>
#include <sstream>

#include "carve_ros/core/common/error.h"

namespace carve::stream {

std::string WindowSchedulerConfig::validate() const {
  std::ostringstream why;
  if (window_size < 2) why << "window_size must be >= 2, got " << window_size << "; ";
  if (overlap < 1 || overlap >= window_size) {
    why << "overlap must be in [1, window_size - 1] = [1, " << window_size - 1 << "], got "
        << overlap << "; ";
  }
  return why.str();
}

WindowScheduler::WindowScheduler(const Config& config) : config_(config) {
  if (const std::string err = config_.validate(); !err.empty()) {
    throw Error("WindowSchedulerConfig: " + err);
  }
}

std::optional<Window> WindowScheduler::push(Frame keyframe) {
  pending_.push_back(std::move(keyframe));
  pending_ids_.push_back(next_keyframe_id_++);
  if (shared_.size() + pending_.size() < static_cast<std::size_t>(config_.window_size)) {
    return std::nullopt;
  }
  return makeWindow(false);
}

std::optional<Window> WindowScheduler::flush() {
  if (pending_.empty()) return std::nullopt;
  return makeWindow(true);
}

Window WindowScheduler::makeWindow(bool is_flush) {
  Window w;
  w.id = next_id_++;
  w.is_flush = is_flush;
  w.num_shared = static_cast<int>(shared_.size());
  w.frames = shared_;
  w.keyframe_ids = shared_ids_;
  w.frames.insert(w.frames.end(), pending_.begin(), pending_.end());
  w.keyframe_ids.insert(w.keyframe_ids.end(), pending_ids_.begin(), pending_ids_.end());
  pending_.clear();
  pending_ids_.clear();
  // The next window starts with this one's last K frames.
  const std::size_t keep = std::min(w.frames.size(), static_cast<std::size_t>(config_.overlap));
  shared_.assign(w.frames.end() - keep, w.frames.end());
  shared_ids_.assign(w.keyframe_ids.end() - keep, w.keyframe_ids.end());
  return w;
}

void WindowScheduler::rollback(const Window& window) {
  const std::size_t n = static_cast<std::size_t>(window.num_shared);
  shared_.assign(window.frames.begin(), window.frames.begin() + n);
  shared_ids_.assign(window.keyframe_ids.begin(), window.keyframe_ids.begin() + n);
}

void WindowScheduler::restart(const Window& window) {
  shared_.clear();
  shared_ids_.clear();
  const std::size_t total = window.frames.size();
  const std::size_t shared = std::min(total, static_cast<std::size_t>(window.num_shared));
  const std::size_t keep = std::min(total - shared, static_cast<std::size_t>(config_.overlap));
  pending_.insert(pending_.begin(), window.frames.end() - keep, window.frames.end());
  pending_ids_.insert(pending_ids_.begin(), window.keyframe_ids.end() - keep,
                      window.keyframe_ids.end());
}

void WindowScheduler::reset() {
  shared_.clear();
  shared_ids_.clear();
  pending_.clear();
  pending_ids_.clear();
}

std::vector<std::int64_t> WindowScheduler::nextSharedIds() const { return shared_ids_; }

}  // namespace carve::stream
