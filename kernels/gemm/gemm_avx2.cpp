// AVX2+FMA micro-kernels: 6 rows × 32 columns as two 6×16 halves (12 ymm accumulators each), so every ISA
// shares the 32-wide packed panel. bf16 weights are widened to fp32 in registers (no AVX2 bf16 dot product).
#include <immintrin.h>

#include "kernels/gemm/gemm_kernels.h"

namespace sure::kernels::gemm_detail {
namespace {

// Half tile: columns [col, col+16) of the panel.
inline void f32_half(int64_t k, const float* a, const float* b, float* tile, int64_t ldt, bool accumulate) {
  __m256 c[6][2];
  for (int r = 0; r < 6; ++r) c[r][0] = c[r][1] = _mm256_setzero_ps();
  for (int64_t p = 0; p < k; ++p, a += 6, b += 32) {
    const __m256 b0 = _mm256_load_ps(b), b1 = _mm256_load_ps(b + 8);
#pragma GCC unroll 6
    for (int r = 0; r < 6; ++r) {
      const __m256 ar = _mm256_broadcast_ss(a + r);
      c[r][0] = _mm256_fmadd_ps(ar, b0, c[r][0]);
      c[r][1] = _mm256_fmadd_ps(ar, b1, c[r][1]);
    }
  }
  for (int r = 0; r < 6; ++r) {
    if (accumulate) {
      c[r][0] = _mm256_add_ps(c[r][0], _mm256_load_ps(tile + r * ldt));
      c[r][1] = _mm256_add_ps(c[r][1], _mm256_load_ps(tile + r * ldt + 8));
    }
    _mm256_store_ps(tile + r * ldt, c[r][0]);
    _mm256_store_ps(tile + r * ldt + 8, c[r][1]);
  }
}

inline void bf16_half(int64_t kpairs, const uint32_t* a, const uint16_t* b, float* tile, int64_t ldt,
                      bool accumulate) {
  __m256 c[6][2];
  for (int r = 0; r < 6; ++r) c[r][0] = c[r][1] = _mm256_setzero_ps();
  const __m256i hi_mask = _mm256_set1_epi32(static_cast<int>(0xffff0000u));
  for (int64_t q = 0; q < kpairs; ++q, a += 6, b += 64) {
    const __m256i v0 = _mm256_load_si256(reinterpret_cast<const __m256i*>(b));
    const __m256i v1 = _mm256_load_si256(reinterpret_cast<const __m256i*>(b + 16));
    const __m256 e0 = _mm256_castsi256_ps(_mm256_slli_epi32(v0, 16));
    const __m256 o0 = _mm256_castsi256_ps(_mm256_and_si256(v0, hi_mask));
    const __m256 e1 = _mm256_castsi256_ps(_mm256_slli_epi32(v1, 16));
    const __m256 o1 = _mm256_castsi256_ps(_mm256_and_si256(v1, hi_mask));
#pragma GCC unroll 6
    for (int r = 0; r < 6; ++r) {
      const __m256i ap = _mm256_set1_epi32(static_cast<int>(a[r]));
      const __m256 ae = _mm256_castsi256_ps(_mm256_slli_epi32(ap, 16));
      const __m256 ao = _mm256_castsi256_ps(_mm256_and_si256(ap, hi_mask));
      c[r][0] = _mm256_fmadd_ps(ae, e0, c[r][0]);
      c[r][0] = _mm256_fmadd_ps(ao, o0, c[r][0]);
      c[r][1] = _mm256_fmadd_ps(ae, e1, c[r][1]);
      c[r][1] = _mm256_fmadd_ps(ao, o1, c[r][1]);
    }
  }
  for (int r = 0; r < 6; ++r) {
    if (accumulate) {
      c[r][0] = _mm256_add_ps(c[r][0], _mm256_load_ps(tile + r * ldt));
      c[r][1] = _mm256_add_ps(c[r][1], _mm256_load_ps(tile + r * ldt + 8));
    }
    _mm256_store_ps(tile + r * ldt, c[r][0]);
    _mm256_store_ps(tile + r * ldt + 8, c[r][1]);
  }
}

}  // namespace

void f32_gemm_6x32__avx2(int64_t k, const float* a, const float* b, float* tile, int64_t ldt,
                         bool accumulate) {
  f32_half(k, a, b, tile, ldt, accumulate);
  f32_half(k, a, b + 16, tile + 16, ldt, accumulate);
}

void bf16_gemm_6x32__avx2(int64_t kpairs, const uint32_t* a, const uint16_t* b, float* tile, int64_t ldt,
                          bool accumulate) {
  bf16_half(kpairs, a, b, tile, ldt, accumulate);
  bf16_half(kpairs, a, b + 32, tile + 16, ldt, accumulate);
}

}  // namespace sure::kernels::gemm_detail
