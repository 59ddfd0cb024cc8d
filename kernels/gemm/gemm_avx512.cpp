// f32_gemm_14x32__avx512: 14 rows × 2 zmm columns = 28 accumulators, 2 panel loads and 14 broadcasts per k.
#include <immintrin.h>

#include "kernels/gemm/gemm_kernels.h"

namespace sure::kernels::gemm_detail {

void f32_gemm_14x32__avx512(int64_t k, const float* a, const float* b, float* tile, int64_t ldt,
                            bool accumulate) {
#define SURE_ROW(r) __m512 c##r##0 = _mm512_setzero_ps(), c##r##1 = _mm512_setzero_ps();
  SURE_ROW(0)
  SURE_ROW(1)
  SURE_ROW(2) SURE_ROW(3) SURE_ROW(4) SURE_ROW(5) SURE_ROW(6) SURE_ROW(7) SURE_ROW(8) SURE_ROW(9) SURE_ROW(10)
      SURE_ROW(11) SURE_ROW(12) SURE_ROW(13)
#undef SURE_ROW
          for (int64_t p = 0; p < k; ++p, a += 14, b += 32) {
    _mm_prefetch(reinterpret_cast<const char*>(b + 32 * 8), _MM_HINT_T0);
    _mm_prefetch(reinterpret_cast<const char*>(b + 32 * 8 + 16), _MM_HINT_T0);
    const __m512 b0 = _mm512_load_ps(b), b1 = _mm512_load_ps(b + 16);
#define SURE_FMA(r)                             \
  {                                             \
    const __m512 ar = _mm512_set1_ps(a[r]);     \
    c##r##0 = _mm512_fmadd_ps(ar, b0, c##r##0); \
    c##r##1 = _mm512_fmadd_ps(ar, b1, c##r##1); \
  }
    SURE_FMA(0)
    SURE_FMA(1)
    SURE_FMA(2) SURE_FMA(3) SURE_FMA(4) SURE_FMA(5) SURE_FMA(6) SURE_FMA(7) SURE_FMA(8) SURE_FMA(9)
        SURE_FMA(10) SURE_FMA(11) SURE_FMA(12) SURE_FMA(13)
#undef SURE_FMA
  }
#define SURE_STORE(r)                                                      \
  if (accumulate) {                                                        \
    c##r##0 = _mm512_add_ps(c##r##0, _mm512_load_ps(tile + r * ldt));      \
    c##r##1 = _mm512_add_ps(c##r##1, _mm512_load_ps(tile + r * ldt + 16)); \
  }                                                                        \
  _mm512_store_ps(tile + r * ldt, c##r##0);                                \
  _mm512_store_ps(tile + r * ldt + 16, c##r##1);
  SURE_STORE(0)
  SURE_STORE(1)
  SURE_STORE(2) SURE_STORE(3) SURE_STORE(4) SURE_STORE(5) SURE_STORE(6) SURE_STORE(7) SURE_STORE(8)
      SURE_STORE(9) SURE_STORE(10) SURE_STORE(11) SURE_STORE(12) SURE_STORE(13)
#undef SURE_STORE
}

}  // namespace sure::kernels::gemm_detail
