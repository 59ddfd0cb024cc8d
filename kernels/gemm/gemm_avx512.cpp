// f32_gemm_14x32__avx512: 14 rows × 2 zmm columns = 28 accumulators, 2 panel loads and 14 broadcasts per k;
// f32_pack_a_14__avx512: its A micro-panel packer; f32_gemm_1x32__avx512: the one-row form (matrix-vector
// products: the camera head's single token), the same per-element FMA chain as row 0 of the 14-row kernel.
#include "kernels/gemm/gemm_kernels.h"
#include "kernels/gemm/gemm_tile_14x32_avx512.h"
#include "kernels/math/x86_simd.h"

namespace sure::kernels::gemm_detail {

void f32_gemm_14x32__avx512(int64_t k, const float* a, const float* b, int64_t ldb, float* tile, int64_t ldt,
                            bool accumulate) {
  SURE_TILE_ZERO_14X32()
  for (int64_t p = 0; p < k; ++p, a += 14, b += ldb) {
    _mm_prefetch(reinterpret_cast<const char*>(b + ldb * 8), _MM_HINT_T0);
    _mm_prefetch(reinterpret_cast<const char*>(b + ldb * 8 + 16), _MM_HINT_T0);
    const __m512 b0 = _mm512_load_ps(b), b1 = _mm512_load_ps(b + 16);
#define SURE_FMA(r)                             \
  {                                             \
    const __m512 ar = _mm512_set1_ps(a[r]);     \
    c##r##0 = _mm512_fmadd_ps(ar, b0, c##r##0); \
    c##r##1 = _mm512_fmadd_ps(ar, b1, c##r##1); \
  }
    SURE_TILE_ROWS_14(SURE_FMA)
#undef SURE_FMA
  }
  SURE_TILE_STORE_14X32()
}

// 16 columns at a time: 14 row loads, an in-register transpose, 16 stores of 14 floats; the k % 16 tail
// element by element.
void f32_gemm_1x32__avx512(int64_t k, const float* a, const float* b, int64_t ldb, float* tile, int64_t ldt,
                           bool accumulate) {
  (void)ldt;
  __m512 c0 = _mm512_setzero_ps(), c1 = _mm512_setzero_ps();
  for (int64_t p = 0; p < k; ++p, b += ldb) {
    const __m512 ar = _mm512_set1_ps(a[p]);
    c0 = _mm512_fmadd_ps(ar, _mm512_load_ps(b), c0);
    c1 = _mm512_fmadd_ps(ar, _mm512_load_ps(b + 16), c1);
  }
  if (accumulate) {
    c0 = _mm512_add_ps(c0, _mm512_load_ps(tile));
    c1 = _mm512_add_ps(c1, _mm512_load_ps(tile + 16));
  }
  _mm512_store_ps(tile, c0);
  _mm512_store_ps(tile + 16, c1);
}

void f32_pack_a_14__avx512(const float* x, int64_t ldx, int rows, int64_t k, float* out) {
  int64_t p = 0;
  for (; p + 16 <= k; p += 16) {
    __m512 r[16];
    for (int i = 0; i < 16; ++i) r[i] = i < rows ? _mm512_loadu_ps(x + i * ldx + p) : _mm512_setzero_ps();
    transpose16(r);
    for (int c = 0; c < 16; ++c) _mm512_mask_storeu_ps(out + (p + c) * 14, 0x3FFF, r[c]);
  }
  for (; p < k; ++p)
    for (int i = 0; i < 14; ++i) out[p * 14 + i] = i < rows ? x[i * ldx + p] : 0.0f;
}

}  // namespace sure::kernels::gemm_detail
