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
