// bf16_gemm_14x32__avx512bf16: vdpbf16ps over k pairs; 28 fp32 accumulators, 2 panel loads (64 bf16) and 14
// 32-bit pair broadcasts per k pair.
#include <immintrin.h>

#include "kernels/gemm/gemm_kernels.h"

namespace sure::kernels::gemm_detail {

void bf16_gemm_14x32__avx512bf16(int64_t kpairs, const uint32_t* a, const uint16_t* b, float* tile,
                                 int64_t ldt, bool accumulate) {
#define SURE_ROW(r) __m512 c##r##0 = _mm512_setzero_ps(), c##r##1 = _mm512_setzero_ps();
  SURE_ROW(0)
  SURE_ROW(1)
  SURE_ROW(2) SURE_ROW(3) SURE_ROW(4) SURE_ROW(5) SURE_ROW(6) SURE_ROW(7) SURE_ROW(8) SURE_ROW(9) SURE_ROW(10)
      SURE_ROW(11) SURE_ROW(12) SURE_ROW(13)
#undef SURE_ROW
          for (int64_t q = 0; q < kpairs; ++q, a += 14, b += 64) {
    _mm_prefetch(reinterpret_cast<const char*>(b + 64 * 8), _MM_HINT_T0);
    _mm_prefetch(reinterpret_cast<const char*>(b + 64 * 8 + 32), _MM_HINT_T0);
    const __m512bh b0 = (__m512bh)_mm512_load_si512(b), b1 = (__m512bh)_mm512_load_si512(b + 32);
#define SURE_DP(r)                                                           \
  {                                                                          \
    const __m512bh ar = (__m512bh)_mm512_set1_epi32(static_cast<int>(a[r])); \
    c##r##0 = _mm512_dpbf16_ps(c##r##0, ar, b0);                             \
    c##r##1 = _mm512_dpbf16_ps(c##r##1, ar, b1);                             \
  }
    SURE_DP(0)
    SURE_DP(1)
    SURE_DP(2) SURE_DP(3) SURE_DP(4) SURE_DP(5) SURE_DP(6) SURE_DP(7) SURE_DP(8) SURE_DP(9) SURE_DP(10)
        SURE_DP(11) SURE_DP(12) SURE_DP(13)
#undef SURE_DP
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
