// The AVX2 + FMA variant of the block update C −= A Bᵀ (surecore/block_lm.h), for 3 ≤ D ≤ 8. Built with the
// AVX2 flags (surecore/CMakeLists.txt) and run only where the registry selects it (kernels/registry.h).
#include <immintrin.h>

namespace sure::core::detail {
namespace {

// N ≤ 4 consecutive doubles of a column in one register (lanes past N read and written as nothing).
template <int N>
__m256d load_part(const double* x) {
  if constexpr (N == 4) return _mm256_loadu_pd(x);
  if constexpr (N == 2) return _mm256_castpd128_pd256(_mm_loadu_pd(x));
  return _mm256_maskload_pd(x, _mm256_setr_epi64x(-1, -(N > 1), -(N > 2), 0));
}
template <int N>
void store_part(double* x, __m256d v) {
  if constexpr (N == 4) return _mm256_storeu_pd(x, v);
  if constexpr (N == 2) return _mm_storeu_pd(x, _mm256_castpd256_pd128(v));
  _mm256_maskstore_pd(x, _mm256_setr_epi64x(-1, -(N > 1), -(N > 2), 0), v);
}

}  // namespace

// C(:, j) −= Σ_k A(:, k) B(j, k) for 3 ≤ D ≤ 8: a column is rows 0..H−1 in one register and the rest (T rows)
// in a second; A's columns stay in registers, one broadcast of B per (j, k).
template <int D>
void subtract_abt__avx2(double* C, const double* A, const double* B) {
  constexpr int H = D < 4 ? D : 4, T = D - H;
  __m256d a_head[D], a_tail[D];
  for (int k = 0; k < D; ++k) {
    a_head[k] = load_part<H>(A + D * k);
    if constexpr (T > 0) a_tail[k] = load_part<T>(A + D * k + H);
  }
  for (int j = 0; j < D; ++j) {
    __m256d head = load_part<H>(C + D * j), tail = _mm256_setzero_pd();
    if constexpr (T > 0) tail = load_part<T>(C + D * j + H);
    for (int k = 0; k < D; ++k) {
      const __m256d b = _mm256_broadcast_sd(B + j + D * k);
      head = _mm256_fnmadd_pd(a_head[k], b, head);
      if constexpr (T > 0) tail = _mm256_fnmadd_pd(a_tail[k], b, tail);
    }
    store_part<H>(C + D * j, head);
    if constexpr (T > 0) store_part<T>(C + D * j + H, tail);
  }
}

template void subtract_abt__avx2<3>(double*, const double*, const double*);
template void subtract_abt__avx2<6>(double*, const double*, const double*);
template void subtract_abt__avx2<7>(double*, const double*, const double*);

}  // namespace sure::core::detail
