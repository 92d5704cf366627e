#include "carve_ros/core/engine/cpu_parallel.h"

#include <algorithm>
#include <atomic>
#include <exception>

#include <ATen/Parallel.h>

// libgomp's ABI (stable since GCC 4.9; Intel's OpenMP runtime provides it too). Weak: null where
// LibTorch's parallel backend is not OpenMP.
extern "C" {
void GOMP_parallel(void (*fn)(void*), void* data, unsigned num_threads, unsigned flags)
    __attribute__((weak));
int omp_get_thread_num() __attribute__((weak));
int omp_get_num_threads() __attribute__((weak));
}

namespace carve::engine {
namespace {

struct Job {
  const std::function<void(int64_t, int64_t)>* body;
  std::atomic<bool> failed{false};
  std::exception_ptr error;
};

void runWorker(void* data) {
  auto* job = static_cast<Job*>(data);
  try {
    (*job->body)(omp_get_thread_num(), omp_get_num_threads());
  } catch (...) {
    if (!job->failed.exchange(true)) job->error = std::current_exception();
  }
}

}  // namespace

void parallelWorkers(int64_t max_workers, const std::function<void(int64_t, int64_t)>& body) {
  const int64_t workers = std::min<int64_t>(max_workers, at::get_num_threads());
  const bool gomp =
      GOMP_parallel != nullptr && omp_get_thread_num != nullptr && omp_get_num_threads != nullptr;
  if (workers <= 1 || !gomp || at::in_parallel_region()) {
    body(0, 1);
    return;
  }
  Job job;
  job.body = &body;
  GOMP_parallel(runWorker, &job, static_cast<unsigned>(workers), 0);
  if (job.error) std::rethrow_exception(job.error);
}

}  // namespace carve::engine
