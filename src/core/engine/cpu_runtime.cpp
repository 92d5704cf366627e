#include "carve_ros/core/engine/cpu_runtime.h"

#include <malloc.h>
#include <unistd.h>

#include <algorithm>
#include <cstdlib>
#include <thread>

#include <ATen/Parallel.h>

// OpenBLAS (Debian's LibTorch GEMM backend) keeps its own thread pool, sized to all cores by
// default; weak so that builds against an MKL LibTorch link too.
extern "C" void openblas_set_num_threads(int num_threads) __attribute__((weak));
// LibTorch's OpenMP runtime (libgomp for Debian's); weak for the same reason.
extern "C" void omp_set_num_threads(int num_threads) __attribute__((weak));
extern "C" int omp_get_max_threads() __attribute__((weak));

namespace carve::engine {

void configureCpuRuntime(int num_threads, bool tune_allocator) {
  if (num_threads > 0) {
    at::set_num_threads(num_threads);
    if (openblas_set_num_threads) openblas_set_num_threads(num_threads);
  }
#ifdef M_MMAP_MAX
  if (tune_allocator) {
    mallopt(M_MMAP_MAX, 0);              // serve big blocks from the heap ...
    mallopt(M_TRIM_THRESHOLD, 1 << 30);  // ... and do not give them back after each layer
    mallopt(M_TOP_PAD, 64 << 20);
  }
#endif
}

CpuThreadsScope::CpuThreadsScope(int threads) {
  if (threads <= 0) return;
  // LibTorch sets each thread's OpenMP count lazily, at its first parallel call: done first here,
  // so that it cannot overwrite ours later.
  const int current = at::get_num_threads();
  if (omp_set_num_threads != nullptr && omp_get_max_threads != nullptr) {
    previous_ = omp_get_max_threads();
    omp_set_num_threads(threads);
  } else {
    previous_ = current;
    process_wide_ = true;
    at::set_num_threads(threads);
  }
}

CpuThreadsScope::~CpuThreadsScope() {
  if (previous_ <= 0) return;
  if (process_wide_) {
    at::set_num_threads(previous_);
  } else {
    omp_set_num_threads(previous_);
  }
}

int hardwareThreads() {
  return static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
}

void reexecWithTunedBlas(char** argv) {
#if defined(__x86_64__)
  if (std::getenv("OPENBLAS_CORETYPE") != nullptr || !__builtin_cpu_supports("avx512f")) return;
  if (setenv("OPENBLAS_CORETYPE", "SKYLAKEX", 0) != 0) return;
  execv("/proc/self/exe", argv);  // only returns on failure: carry on with the default kernels
#else
  (void)argv;
#endif
}

}  // namespace carve::engine
