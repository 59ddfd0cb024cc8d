// Shared by the benchmark commands: timing with warm-up and medians, random inputs, OpenBLAS by dlopen.
#pragma once

#include <cstdint>
#include <functional>
#include <string>
#include <vector>

namespace sure::app {

struct Timing {
  double min_s, median_s, max_s;
};

// Runs fn until both `reps` runs and `min_seconds` are reached (after one warm-up run; at most 200 runs).
Timing TimeIt(const std::function<void()>& fn, int reps, double min_seconds);

std::vector<float> RandomNormal(size_t n, uint32_t seed, float scale);

// OpenBLAS through dlopen (a benchmark-only comparison, never a product dependency; absent in static
// builds). OpenBLAS reads OPENBLAS_CORETYPE once, when it is loaded: `coretype` null clears it (and
// OPENBLAS_L2_SIZE, which this machine class sets for older OpenBLAS builds) so that OpenBLAS runs its
// native kernels; a name (e.g. "Haswell": its AVX2 kernels) forces that core.
struct OpenBlas {
  using Sgemm = void (*)(int, int, int, int, int, int, float, const float*, int, const float*, int, float,
                         float*, int);
  using SetThreads = void (*)(int);
  Sgemm sgemm = nullptr;
  SetThreads set_threads = nullptr;
  std::string core;
  explicit OpenBlas(const char* coretype);
  bool ok() const { return sgemm && set_threads; }
  // Row-major Y[m, n] = X[m, k] · Wᵀ with W [n, k], on `threads` threads.
  void gemm(int m, int n, int k, const float* x, const float* w, float* y, int threads) const;
};

// "AMD EPYC 7B13 ..." from /proc/cpuinfo, or "unknown CPU".
std::string CpuModelName();

}  // namespace sure::app
