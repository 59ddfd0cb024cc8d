// Operator-level threading. Micro-kernels are single-threaded and pure; operators split their work into a
// fixed number of independent chunks and run them with parallel_for, so each output element is computed by
// exactly one chunk in a fixed order and results never depend on the thread count.
#pragma once

#include <cstdint>

#if defined(SURE_HAVE_OPENMP)
#include <omp.h>
#endif

namespace sure::kernels {

// Runs body(i) for i in [0, n) on up to `threads` threads (static schedule). threads <= 1 runs inline.
template <class Body>
void parallel_for(int64_t n, int threads, Body&& body) {
#if defined(SURE_HAVE_OPENMP)
  if (threads > 1 && n > 1) {
#pragma omp parallel for num_threads(threads) schedule(static)
    for (int64_t i = 0; i < n; ++i) body(i);
    return;
  }
#endif
  for (int64_t i = 0; i < n; ++i) body(i);
}

// Threads the machine offers (OpenMP's default team size, or 1 without OpenMP).
inline int max_threads() {
#if defined(SURE_HAVE_OPENMP)
  return omp_get_max_threads();
#else
  return 1;
#endif
}

}  // namespace sure::kernels
