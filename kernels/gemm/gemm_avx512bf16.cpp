// bf16_gemm_14x32__avx512bf16: vdpbf16ps over k pairs; 28 fp32 accumulators, 2 panel loads (64 bf16) and 14
// 32-bit pair broadcasts per k pair; bf16_pack_a_14__avx512bf16: its A micro-panel packer.
#include "kernels/gemm/gemm.h"
#include "kernels/gemm/gemm_kernels.h"
#include "kernels/gemm/gemm_tile_14x32_avx512.h"
#include "kernels/math/x86_simd.h"

namespace sure::kernels::gemm_detail {

void bf16_gemm_14x32__avx512bf16(int64_t kpairs, const uint32_t* a, const uint16_t* b, int64_t ldb,
                                 float* tile, int64_t ldt, bool accumulate) {
  SURE_TILE_ZERO_14X32()
  for (int64_t q = 0; q < kpairs; ++q, a += 14, b += ldb) {
    _mm_prefetch(reinterpret_cast<const char*>(b + ldb * 8), _MM_HINT_T0);
    _mm_prefetch(reinterpret_cast<const char*>(b + ldb * 8 + 32), _MM_HINT_T0);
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

// 16 pairs (32 columns) at a time: per row, vcvtne2ps2bf16 turns 32 floats into 16 bf16 pairs in order;
// the 16 × 16 transpose of the pairs gives the panel's 16 k-pair rows. The tail pair by pair.
void bf16_pack_a_14__avx512bf16(const float* x, int64_t ldx, int rows, int kvalid, int64_t kpairs,
                                uint32_t* out) {
  int64_t q = 0;
  for (; 2 * q + 32 <= kvalid; q += 16) {
    __m512 r[16];
    for (int i = 0; i < 16; ++i) {
      const float* src = x + i * ldx + 2 * q;
      r[i] = i < rows ? _mm512_castsi512_ps(
                            (__m512i)_mm512_cvtne2ps_pbh(_mm512_loadu_ps(src + 16), _mm512_loadu_ps(src)))
                      : _mm512_setzero_ps();
    }
    transpose16(r);
    for (int c = 0; c < 16; ++c) _mm512_mask_storeu_ps(out + (q + c) * 14, 0x3FFF, r[c]);
  }
  for (; q < kpairs; ++q)
    for (int i = 0; i < 14; ++i) {
      const float* row = x + i * ldx;
      const uint32_t lo = i < rows && 2 * q < kvalid ? f32_to_bf16(row[2 * q]) : 0u;
      const uint32_t hi = i < rows && 2 * q + 1 < kvalid ? f32_to_bf16(row[2 * q + 1]) : 0u;
      out[q * 14 + i] = lo | (hi << 16);
    }
}

}  // namespace sure::kernels::gemm_detail
