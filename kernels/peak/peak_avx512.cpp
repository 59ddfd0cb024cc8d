#include "kernels/math/x86_simd.h"

namespace sure::kernels {

double fma_peak_avx512(long iters) {
  // Twelve independent chains (2 FMA pipes × 4-cycle latency needs ≥ 8). They start from different values
  // and pass through an empty asm each iteration: with equal starting values the compiler can prove the
  // chains identical and keep one, and the probe would then time a single latency-bound chain while counting
  // the flops of twelve, overstating the peak.
  __m512 a0 = _mm512_set1_ps(1.00f), a1 = _mm512_set1_ps(1.01f), a2 = _mm512_set1_ps(1.02f),
         a3 = _mm512_set1_ps(1.03f);
  __m512 a4 = _mm512_set1_ps(1.04f), a5 = _mm512_set1_ps(1.05f), a6 = _mm512_set1_ps(1.06f),
         a7 = _mm512_set1_ps(1.07f);
  __m512 a8 = _mm512_set1_ps(1.08f), a9 = _mm512_set1_ps(1.09f), a10 = _mm512_set1_ps(1.10f),
         a11 = _mm512_set1_ps(1.11f);
  const __m512 m = _mm512_set1_ps(0.999999f), c = _mm512_set1_ps(1e-7f);
  for (long i = 0; i < iters; ++i) {
    a0 = _mm512_fmadd_ps(a0, m, c), a1 = _mm512_fmadd_ps(a1, m, c), a2 = _mm512_fmadd_ps(a2, m, c);
    a3 = _mm512_fmadd_ps(a3, m, c), a4 = _mm512_fmadd_ps(a4, m, c), a5 = _mm512_fmadd_ps(a5, m, c);
    a6 = _mm512_fmadd_ps(a6, m, c), a7 = _mm512_fmadd_ps(a7, m, c), a8 = _mm512_fmadd_ps(a8, m, c);
    a9 = _mm512_fmadd_ps(a9, m, c), a10 = _mm512_fmadd_ps(a10, m, c), a11 = _mm512_fmadd_ps(a11, m, c);
    __asm__ volatile(""
                     : SURE_X86_ZMM_PIN(a0), SURE_X86_ZMM_PIN(a1), SURE_X86_ZMM_PIN(a2), SURE_X86_ZMM_PIN(a3),
                       SURE_X86_ZMM_PIN(a4), SURE_X86_ZMM_PIN(a5), SURE_X86_ZMM_PIN(a6), SURE_X86_ZMM_PIN(a7),
                       SURE_X86_ZMM_PIN(a8), SURE_X86_ZMM_PIN(a9), SURE_X86_ZMM_PIN(a10),
                       SURE_X86_ZMM_PIN(a11));
  }
  __m512 s = _mm512_add_ps(_mm512_add_ps(_mm512_add_ps(a0, a1), _mm512_add_ps(a2, a3)),
                           _mm512_add_ps(_mm512_add_ps(a4, a5), _mm512_add_ps(a6, a7)));
  s = _mm512_add_ps(s, _mm512_add_ps(_mm512_add_ps(a8, a9), _mm512_add_ps(a10, a11)));
  alignas(64) float out[16];
  _mm512_store_ps(out, s);
  volatile float sink = out[0];
  (void)sink;
  return double(iters) * 12 * 16 * 2;
}

}  // namespace sure::kernels
