// Measured fp32 FMA peak of one core at the active ISA level: a dependency-free stream of vector FMAs
// (12 independent accumulators, enough to cover FMA latency × throughput on current x86 cores). Benchmarks
// report kernel GFLOP/s against this figure measured in the same run.
#pragma once

namespace sure::kernels {

// Runs for about `seconds` and returns GFLOP/s (2 flops per FMA lane) on the calling thread.
double measure_fma_peak_gflops(double seconds);

// The same stream on `threads` threads at once; returns their summed GFLOP/s (on SMT siblings or under
// frequency limits this is less than threads × the one-thread figure, which is why it is measured, not
// assumed).
double measure_fma_peak_gflops_threads(double seconds, int threads);

}  // namespace sure::kernels
