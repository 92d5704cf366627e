#pragma once

namespace carve::engine {

// Process-wide CPU settings for running the network; call before the first forward. Both are
// opt-in because they change the whole process, not just the engine: inside a shared nodelet
// manager the camera driver, the OctoMap nodelet and others live in the same process, and a
// network that takes every core and keeps every freed block starves them (review B11). The
// nodelet therefore leaves both alone by default; the CLI tools own their process and ask for
// both (their measured speed depends on it).
// - num_threads > 0 sets LibTorch's intra-op thread count and OpenBLAS's own pool to it (on
//   these machines LibTorch otherwise starts with the libraries' default); 0 leaves both as the
//   process has them.
// - tune_allocator: glibc malloc otherwise mmaps large tensors and unmaps them on every free, so
//   each layer page-faults its activations in again (measured: a large share of a CPU forward).
//   With it, big blocks come from the heap and freed memory stays there (M_MMAP_MAX 0,
//   M_TRIM_THRESHOLD 1 GB, M_TOP_PAD 64 MB): the engine's peak RSS is unchanged, but the process
//   never gives that memory back to the system, so co-located code cannot reuse it.
void configureCpuRuntime(int num_threads, bool tune_allocator);

// The engine's thread count as a parameter of a forward instead of a process setting: while it
// lives, LibTorch's CPU work issued from the calling thread runs on `threads` threads, and the
// thread's previous count comes back when it ends. OpenMP's count is per thread, so the other
// threads of a shared nodelet manager keep theirs. It covers everything the engine runs on
// OpenMP: ATen's kernels and oneDNN (bf16 GEMMs, the engine's fp32 GEMMs and attention,
// cpu_gemm.h); OpenBLAS's process-wide pool (at::mm in fp32, left to few small products) is not
// touched. threads <= 0 changes nothing. Why not rely on the process's count: LibTorch sizes
// its pool by cpuinfo's physical cores, which is 1 on this machine kind (2 vCPUs), so a
// forward that leaves it alone runs every OpenMP part, bf16 GEMMs included, on one core.
// Without OpenMP symbols (another parallel backend) it falls back to at::set_num_threads, which
// is process-wide.
class CpuThreadsScope {
 public:
  explicit CpuThreadsScope(int threads);
  ~CpuThreadsScope();
  CpuThreadsScope(const CpuThreadsScope&) = delete;
  CpuThreadsScope& operator=(const CpuThreadsScope&) = delete;

 private:
  int previous_ = 0;  // 0: nothing to restore
  bool process_wide_ = false;
};

// std::thread::hardware_concurrency(), at least 1: what a tool asking for "all cores" passes.
int hardwareThreads();

// OpenBLAS 0.3.21 (Debian 12) does not know AMD Zen 4 and falls back to its AVX2 "Haswell"
// kernels; its AVX-512 "SkylakeX" kernels are 1.4x faster there (measured: sgemm 2082x1024x4096,
// 59 -> 83 GFLOP/s per core). The core type is read when the library loads, so a tool calls this
// first thing in main(): when the CPU has AVX-512 and OPENBLAS_CORETYPE is unset, it sets it and
// re-executes the program (argv unchanged). Returns only when no re-exec was needed or it failed.
void reexecWithTunedBlas(char** argv);

}  // namespace carve::engine
