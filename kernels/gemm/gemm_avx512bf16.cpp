// bf16_gemm_14x32__avx512bf16: vdpbf16ps over k pairs; 28 fp32 accumulators, 2 panel loads (64 bf16) and 14
// 32-bit pair broadcasts per k pair.
#include <immintrin.h>

#include "kernels/gemm/gemm_kernels.h"
#include "kernels/gemm/gemm_tile_14x32_avx512.h"

namespace sure::kernels::gemm_detail {

void bf16_gemm_14x32__avx512bf16(int64_t kpairs, const uint32_t* a, const uint16_t* b, float* tile,
                                 int64_t ldt, bool accumulate) {
  SURE_TILE_ZERO_14X32()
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
    SURE_TILE_ROWS_14(SURE_DP)
#undef SURE_DP
  }
  SURE_TILE_STORE_14X32()
}

}  // namespace sure::kernels::gemm_detail
