#pragma once

namespace carve::engine {

// Process-wide CPU settings for running the network; call once before the first forward.
// - LibTorch's intra-op thread count (it defaults to 1 on these machines): num_threads > 0 sets
//   it (and OpenBLAS's own pool), 0 keeps the libraries' choice.
// - glibc malloc: large tensors are otherwise mmap'd and unmapped on every free, so each layer
//   page-faults its activations in again (measured: a large share of a CPU forward). We keep
//   freed memory in the heap instead; peak RSS is unchanged.
void configureCpuRuntime(int num_threads);

}  // namespace carve::engine

namespace carve::engine {

// OpenBLAS 0.3.21 (Debian 12) does not know AMD Zen 4 and falls back to its AVX2 "Haswell"
// kernels; its AVX-512 "SkylakeX" kernels are 1.4x faster there (measured: sgemm 2082x1024x4096,
// 59 -> 83 GFLOP/s per core). The core type is read when the library loads, so a tool calls this
// first thing in main(): when the CPU has AVX-512 and OPENBLAS_CORETYPE is unset, it sets it and
// re-executes the program (argv unchanged). Returns only when no re-exec was needed or it failed.
void reexecWithTunedBlas(char** argv);

}  // namespace carve::engine
