#pragma once

#include <cstdint>
#include <functional>

namespace carve::engine {

// Runs body(worker, workers) once on each of `workers` threads of the calling thread's LibTorch
// (OpenMP) team, workers = min(max_workers, at::get_num_threads()), and waits; the first
// exception a worker throws is rethrown here. Inside, LibTorch ops and oneDNN run sequentially on
// their worker. Why not at::parallel_for: its OpenMP implementation is header code that needs
// the including file compiled with -fopenmp, which this build does not add, so in the engine's
// files it silently ran serially. Without -fopenmp this calls libgomp's GOMP_parallel (what an
// `omp parallel` compiles to; looked up weakly): where it is missing, inside a parallel region
// or with one thread, body(0, 1) runs on the calling thread.
void parallelWorkers(int64_t max_workers, const std::function<void(int64_t, int64_t)>& body);

}  // namespace carve::engine
