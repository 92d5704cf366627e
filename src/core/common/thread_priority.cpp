#include "carve_ros/core/common/thread_priority.h"

#include <cerrno>
#include <cstring>

#include <sys/resource.h>
#include <sys/syscall.h>
#include <unistd.h>

namespace carve {
namespace {

// setpriority(PRIO_PROCESS, tid) addresses one thread on Linux (a process-wide value elsewhere).
id_t currentThreadId() { return static_cast<id_t>(::syscall(SYS_gettid)); }

}  // namespace

std::string setThreadNice(int nice) {
  if (nice < 0 || nice > 19) return "nice must be in [0, 19], got " + std::to_string(nice);
  if (::setpriority(PRIO_PROCESS, currentThreadId(), nice) != 0) {
    return "setpriority(" + std::to_string(nice) + "): " + std::strerror(errno);
  }
  return {};
}

int threadNice() {
  return ::getpriority(PRIO_PROCESS, currentThreadId());
}

}  // namespace carve
