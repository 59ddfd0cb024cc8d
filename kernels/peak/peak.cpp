#include "kernels/peak/peak.h"

#include <chrono>
#include <vector>

#include "kernels/cpu.h"
#include "kernels/parallel.h"

namespace sure::kernels {

#if defined(SURE_KERNELS_AVX512)
double fma_peak_avx512(long iters);  // returns flops done
#endif
#if defined(SURE_KERNELS_AVX2)
double fma_peak_avx2(long iters);
#endif

double measure_fma_peak_gflops(double seconds) {
  double (*fn)(long) = nullptr;
#if defined(SURE_KERNELS_AVX512)
  if (active_isa() == Isa::avx512) fn = fma_peak_avx512;
#endif
#if defined(SURE_KERNELS_AVX2)
  if (!fn && active_isa() != Isa::scalar) fn = fma_peak_avx2;
#endif
  if (!fn) return 0.0;
  fn(1 << 20);  // warm up (clock ramp)
  double best = 0;
  const auto t_end = std::chrono::steady_clock::now() + std::chrono::duration<double>(seconds);
  while (std::chrono::steady_clock::now() < t_end) {
    const auto t0 = std::chrono::steady_clock::now();
    const double flops = fn(1 << 22);
    const double dt = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    if (flops / dt > best) best = flops / dt;
  }
  return best * 1e-9;
}

double measure_fma_peak_gflops_threads(double seconds, int threads) {
  if (threads <= 1) return measure_fma_peak_gflops(seconds);
  std::vector<double> each(threads, 0.0);
  parallel_for(threads, threads, [&](int64_t i) { each[i] = measure_fma_peak_gflops(seconds); });
  double sum = 0;
  for (double g : each) sum += g;
  return sum;
}

}  // namespace sure::kernels
